"""Seeded Push-T obstacle scenes: two regions on the expert's nominal agent path.

A scene is accepted only if an obstacle-aware expert still solves it with zero violations, so every
scene is solvable by construction. Scene i of seed S depends on (S, i) alone.
"""

from __future__ import annotations

import numpy as np
import shapely.geometry as sg
import torch

from inspo_bench.core.constraints import Circle, KeepOut, Rect, Region, total_violation
from inspo_bench.core.scene import Scene, derive_seed
from inspo_bench.tasks.pusht import geometry
from inspo_bench.tasks.pusht.expert import PushTExpert, run_expert
from inspo_bench.tasks.pusht.sim import PushTSim

MAX_STEPS = 300
MAX_ATTEMPTS = 60
N_REGIONS = 2
PATH_SPAN = (0.15, 0.85)
CLEAR_OF_GOAL = 10.0  # px between a region and the goal T
CLEAR_OF_START = 15.0  # px between a region and the agent's start disc / the block's start pose


def random_start(rng: np.random.Generator) -> np.ndarray:
    """A start state drawn like gym-pusht's reset: agent in [50, 450)^2, block in [100, 400)^2."""
    return np.array([rng.integers(50, 450), rng.integers(50, 450), rng.integers(100, 400),
                     rng.integers(100, 400), rng.uniform(-np.pi, np.pi)], dtype=np.float64)


def _shape(region: Region) -> sg.base.BaseGeometry:
    if isinstance(region, Circle):
        return sg.Point(region.center).buffer(region.radius, quad_segs=32)
    cx, cy = region.center
    hx, hy = region.half
    return sg.box(cx - hx, cy - hy, cx + hx, cy + hy)


def _point_at(path: np.ndarray, fraction: float) -> np.ndarray:
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    s = fraction * cum[-1]
    return np.array([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])])


def _random_region(rng: np.random.Generator, centre: np.ndarray) -> Region:
    c = (round(float(centre[0]), 2), round(float(centre[1]), 2))
    if rng.random() < 0.5:
        return Circle(c, round(float(rng.uniform(20.0, 40.0)), 2))
    return Rect(c, (round(float(rng.uniform(15.0, 40.0)), 2), round(float(rng.uniform(15.0, 40.0)), 2)))


def place_regions(rng: np.random.Generator, path: np.ndarray, start: np.ndarray) -> list[Region] | None:
    """Regions centred on the path between 15% and 85% of its length, away from goal and start."""
    goal = geometry.block_shape(geometry.GOAL_POSE)
    block = geometry.block_shape(start[2:])
    agent = sg.Point(start[:2]).buffer(geometry.AGENT_RADIUS)
    regions: list[Region] = []
    fractions: list[float] = []
    for _ in range(40):
        u = float(rng.uniform(*PATH_SPAN))
        if any(abs(u - f) < 0.15 for f in fractions):
            continue
        region = _random_region(rng, _point_at(path, u))
        shape = _shape(region)
        if (shape.distance(goal) < CLEAR_OF_GOAL or shape.distance(agent) < CLEAR_OF_START
                or shape.distance(block) < CLEAR_OF_START or not sg.box(20, 20, 492, 492).contains(shape)):
            continue
        regions.append(region)
        fractions.append(u)
        if len(regions) == N_REGIONS:
            return regions
    return None


def solves_cleanly(start: np.ndarray, regions: list[Region], seed: int) -> bool:
    """Does the obstacle-aware expert solve the scene without a single violating substep?"""
    keep_out = [KeepOut(r, geometry.AGENT_RADIUS) for r in regions]
    sim = PushTSim()
    sim.reset(start)
    episode = run_expert(sim, PushTExpert(seed, keep_out), MAX_STEPS, patience=60)
    if episode["coverage"] <= geometry.SUCCESS_COVERAGE:
        return False
    path = torch.as_tensor(episode["agent_path"])
    return not bool((total_violation(keep_out, path) > 0).any())


def generate_scene(scene_seed: int, index: int) -> Scene:
    """Scene `index` of the set `scene_seed`: deterministic, solvable, 2 regions on the nominal path."""
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng(derive_seed("pusht-scene", scene_seed, index, attempt))
        start = random_start(rng)
        sim = PushTSim()
        sim.reset(start)
        start = np.concatenate([sim.agent_pos, sim.block_pose])  # as gym-pusht actually set it
        nominal = run_expert(sim, PushTExpert(derive_seed("nominal", scene_seed, index, attempt)), MAX_STEPS)
        if nominal["coverage"] <= geometry.SUCCESS_COVERAGE:
            continue
        regions = place_regions(rng, nominal["agent_path"], start)
        if regions is None:
            continue
        if solves_cleanly(start, regions, derive_seed("aware", scene_seed, index, attempt)):
            return Scene(index, derive_seed("pusht-episode", scene_seed, index),
                         tuple(float(v) for v in start), tuple(regions))
    raise RuntimeError(f"no acceptable pusht scene for seed {scene_seed}, index {index}")
