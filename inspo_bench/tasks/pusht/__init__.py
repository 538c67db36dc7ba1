"""Push-T on PyPI's gym-pusht (pymunk 6), with deployment-time obstacle regions."""

from inspo_bench.tasks.base import TaskPackage

PACKAGE = TaskPackage(
    name="pusht",
    task="inspo_bench.tasks.pusht.task:PushTTask",
    score_label="Score",
    length_unit="px",
    scene_generator="inspo_bench.tasks.pusht.scenes:generate_scene",
    heldout_start="inspo_bench.tasks.pusht.scenes:random_start",
    demo_episode="inspo_bench.tasks.pusht.demos:demo_episode",
)
