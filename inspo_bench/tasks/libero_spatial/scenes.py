"""LIBERO-Spatial trials: trial i is task i // 5 from its first official initial state, with seed i % 5 (the
policy's noise, and the expert's style), so 10 tasks x 5 seeds = 50; the obstacle's path is the task's.

The path is derived from the expert's nominal motion: the scripted expert with a middle-of-the-range
style (straight carry, no pauses) is played once per task, and the sphere sweeps across its carry, at right
angles to it in the horizontal plane, through the point where the grip site is halfway along the carry,
passing that point at the very step the nominal carry does. A trial's init_state is (task, initial state,
seed, centre x, y, z, sweep direction x, y, nominal step at mid-carry); the suite's [options.obstacle]
gives the radius, the sweep's amplitude and its period.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from inspo_bench.core.scene import Scene, derive_seed
from inspo_bench.tasks.arm.obstacle import ObstaclePath
from inspo_bench.tasks.libero_spatial.sim import BOWL, LiberoSim

TASKS = 10
SEEDS_PER_TASK = 5
INIT_STATES = 50
MAX_STEPS = 220  # LIBERO-Spatial's usual episode limit
NO_OBSTACLE = np.array([0.0, 0.0, -1.0])  # expert runs are nominal: the sphere is parked under the floor
DEMO_OBSTACLE_RADIUS = 0.05  # the worlds scenes and demonstrations use draw it this size (never in the way)
# The sweep of a demonstration's sphere (demos --sweep): the suites' [options.obstacle], radius, amplitude (m)
# and period (control steps); it passes the nominal carry's midpoint up to SWEEP_SHIFT steps off the nominal step.
DEMO_SWEEP = (0.05, 0.1, 80.0)
SWEEP_SHIFT = 40


def task_list(text: str) -> list[int]:
    """Task indices from a command line: '4', '4,6,9' or '0-9' (the benchmarks' --tasks)."""
    tasks: list[int] = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        tasks += range(int(first), int(last or first) + 1)
    return tasks


@functools.cache
def shared_world(task: int) -> LiberoSim:
    """One world per task per process, shared by the scene generator and the demonstrations (~15 s to build)."""
    from inspo_bench.tasks.libero_spatial.libero import spatial_tasks

    return LiberoSim(spatial_tasks()[task], DEMO_OBSTACLE_RADIUS, rendered=False)


@functools.cache
def nominal_crossing(task: int, init: int = 0) -> tuple[float, ...]:
    """(centre x, y, z, sweep direction x, y, step): where and when the nominal carry from the official
    initial state `init` is halfway (the trials start from the first)."""
    from inspo_bench.tasks.libero_spatial.expert import LiberoExpert, Style

    sim = shared_world(task)
    sim.reset(init, NO_OBSTACLE)
    expert = LiberoExpert(Style.nominal(), np.random.default_rng(0))
    carry: list[tuple[int, np.ndarray]] = []
    for step in range(MAX_STEPS):
        sim.step(expert.act(sim))
        if expert.phase == "carry":
            carry.append((step + 1, (sim.eef_pos + sim.pos(BOWL)) / 2))  # between the gripper and the bowl
        if expert.done:
            break
    if len(carry) < 2:
        raise RuntimeError(f"LIBERO-Spatial task {task}: the nominal expert never carried the bowl")
    points = np.array([p for _, p in carry])
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    middle = int(np.argmin(np.abs(along - along[-1] / 2)))
    heading = (points[-1] - points[0])[:2]
    sweep = np.array([-heading[1], heading[0]]) / max(float(np.linalg.norm(heading)), 1e-9)
    return (*(float(v) for v in points[middle]), *(float(v) for v in sweep), float(carry[middle][0]))


def sweep_path(crossing: Sequence[float], radius: float, amplitude: float, period: float,
               shift: float = 0.0) -> ObstaclePath:
    """The sphere's path across a nominal carry (`nominal_crossing`), at right angles to it, passing its
    midpoint `shift` steps after the nominal step (0 in the trials)."""
    cx, cy, cz, nx, ny, step = crossing
    return ObstaclePath(radius, (cx, cy, cz), (amplitude * nx, amplitude * ny, 0.0), period,
                        -2 * np.pi * (step + shift) / period)


def generate_scene(seed: int, index: int) -> Scene:
    if not 0 <= index < TASKS * SEEDS_PER_TASK:
        raise ValueError(f"LIBERO-Spatial has {TASKS * SEEDS_PER_TASK} trials (10 tasks x 5 seeds), not {index + 1}")
    task, k = divmod(index, SEEDS_PER_TASK)
    return Scene(index, derive_seed("libero_spatial-noise", seed, index), (task, 0, k, *nominal_crossing(task)), ())


def random_start(rng: np.random.Generator) -> tuple[float, ...]:
    """An obstacle-free held-out start: any task from one of its other 49 official initial states."""
    return (int(rng.integers(TASKS)), int(rng.integers(1, INIT_STATES)), 0, *NO_OBSTACLE, 0.0, 0.0, 0.0)
