"""robomimic-style Can pick-and-place on robosuite 1.5, with a moving keep-out sphere and an upright limit."""

from inspo_bench.core.task import TaskPackage

PACKAGE = TaskPackage.shipped(__name__, "CanTask", score_label="SR", length_unit="m")
