"""Push-T on PyPI's gym-pusht (pymunk 6), with deployment-time obstacle regions."""

from inspo_bench.core.task import TaskPackage

PACKAGE = TaskPackage.shipped(__name__, "PushTTask", score_label="Score", length_unit="px")
