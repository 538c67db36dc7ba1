"""LIBERO-Spatial (the real benchmark's 10 tasks, offline through the [libero] extra) with a sphere sweeping
across the carry: the simulator, the policy's cameras, a scripted expert, trials and the runner's task."""

from inspo_bench.core.task import TaskPackage

# 50 demonstrations per task: episode i is task i % 10 from its official initial state (i // 10) % 50.
# Scene version 2: the obstacle's path follows the expert's nominal carry, which the per-task rim order moved.
# Task version 2: the gripper goes to the nearest of the expert's levels (sim.gripper_command).
# Render version 2: the rendered suite's frames draw a distractor sphere of each row's own (task.distractor_centre).
PACKAGE = TaskPackage.shipped(__name__, "LiberoSpatialTask", score_label="SR", length_unit="m", demo_episodes=500,
                              scene_version=2, task_version=2, render_version=2)
