"""Can trials: the can's start pose (x, y in bin 1, yaw) varies; the obstacle's path is the suite's, fixed.

A trial is accepted only if the scripted expert (with its style drawn from the same seed) completes it
without the obstacle, so every benchmark trial is solvable.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from inspo_bench.core.scene import Scene
from inspo_bench.tasks.arm.expert import solvable_scene

if TYPE_CHECKING:
    from inspo_bench.tasks.can.sim import CanSim

BIN1_CENTRE = (0.1, -0.25)
X_HALF, Y_HALF = 0.08, 0.11
MAX_STEPS = 400
MAX_TRIES = 20
NO_OBSTACLE = np.array([0.0, 0.0, -1.0])  # expert runs are nominal: the sphere is parked under the floor


def random_start(rng: np.random.Generator) -> tuple[float, float, float]:
    return (BIN1_CENTRE[0] + float(rng.uniform(-X_HALF, X_HALF)), BIN1_CENTRE[1] + float(rng.uniform(-Y_HALF, Y_HALF)),
            float(rng.uniform(0.0, np.pi)))


def expert_solves(start: tuple[float, float, float], seed: int) -> bool:
    from inspo_bench.tasks.can.expert import CanExpert, Style, run_expert

    sim = shared_sim()
    sim.reset(start[:2], start[2], NO_OBSTACLE)
    rng = np.random.default_rng(seed)
    return bool(run_expert(sim, CanExpert(Style.sample(rng), rng), MAX_STEPS)["success"])


_SIM: CanSim | None = None


def shared_sim() -> CanSim:
    """One MuJoCo model per process, shared by the scene generator and the demonstrations (~2 s to build)."""
    global _SIM
    if _SIM is None:
        from inspo_bench.tasks.can.sim import CanSim

        _SIM = CanSim()
    return _SIM


def generate_scene(seed: int, index: int) -> Scene:
    return solvable_scene("can", seed, index, random_start, expert_solves, MAX_TRIES)
