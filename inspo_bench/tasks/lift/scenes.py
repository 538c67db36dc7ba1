"""Lift trials: the cube's start pose (x, y within robosuite's +-3 cm, yaw) and the sphere's jitter vary.

A trial's init_state is (x, y, yaw, jx, jy, jz), the jitter in [-1, 1]^3, which the suite scales
([options.obstacle] jitter) around its point over the block. A trial is accepted only if the scripted
expert (its style drawn from the same seed) lifts the block without the obstacle, so every trial is
solvable.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from inspo_bench.core.scene import Scene
from inspo_bench.tasks.arm.expert import solvable_scene

if TYPE_CHECKING:
    from inspo_bench.tasks.lift.sim import LiftSim

XY_HALF = 0.03
MAX_STEPS = 200
MAX_TRIES = 20
NO_OBSTACLE = np.array([0.0, 0.0, -1.0])  # expert runs are nominal: the sphere is parked under the floor
DEMO_OBSTACLE_RADIUS = 0.04  # the expert's world draws the sphere this size (it is never in its way)


def random_start(rng: np.random.Generator) -> tuple[float, ...]:
    x, y = (float(v) for v in rng.uniform(-XY_HALF, XY_HALF, size=2))
    return (x, y, float(rng.uniform(0.0, np.pi / 2)), *(float(v) for v in rng.uniform(-1.0, 1.0, size=3)))


_SIM: LiftSim | None = None


def shared_sim() -> LiftSim:
    """One MuJoCo model per process, shared by the scene generator and the demonstrations."""
    global _SIM
    if _SIM is None:
        from inspo_bench.tasks.lift.sim import LiftSim

        _SIM = LiftSim(DEMO_OBSTACLE_RADIUS)
    return _SIM


def expert_solves(start: tuple[float, ...], seed: int) -> bool:
    from inspo_bench.tasks.lift.expert import LiftExpert, Style, run_expert

    sim = shared_sim()
    sim.reset(start[:2], start[2], NO_OBSTACLE)
    return bool(run_expert(sim, LiftExpert(Style.sample(np.random.default_rng(seed))), MAX_STEPS)["success"])


def generate_scene(seed: int, index: int) -> Scene:
    return solvable_scene("lift", seed, index, random_start, expert_solves, MAX_TRIES)
