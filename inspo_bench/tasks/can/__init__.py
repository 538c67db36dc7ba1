"""robomimic-style Can pick-and-place on robosuite 1.5, with a moving keep-out sphere and an upright limit."""

from inspo_bench.tasks.base import TaskPackage

PACKAGE = TaskPackage(
    name="can",
    task="inspo_bench.tasks.can.task:CanTask",
    score_label="SR",
    length_unit="m",
    scene_generator="inspo_bench.tasks.can.scenes:generate_scene",
    heldout_start="inspo_bench.tasks.can.scenes:random_start",
    demo_episode="inspo_bench.tasks.can.demos:demo_episode",
)
