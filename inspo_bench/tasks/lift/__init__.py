"""robosuite Lift on a Panda with a static sphere over the block, introduced only at deployment (Table III)."""

from inspo_bench.core.task import TaskPackage

# The paper's 55 demonstrations, and its Table III: 10 trials per method, reported as counts.
PACKAGE = TaskPackage.shipped(__name__, "LiftTask", score_label="SR", length_unit="m", demo_episodes=55,
                              count_trials=10)
