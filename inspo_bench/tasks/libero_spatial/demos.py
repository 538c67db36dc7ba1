"""One LIBERO-Spatial expert demonstration: episode i is task i % 10 from its official initial state
(i // 10) % 50, so any first 10k episodes cover the tasks evenly; the expert's style is derived from the seed.

A stored state row is the task's index followed by the MuJoCo state (time, qpos, qvel), so that a row alone
says which world to restore it in (`LiberoSpatialTask.restore`). With `sweep` > 0, that share of the episodes
has a sphere sweeping across its carry as in the trials (across the nominal carry from the episode's own initial
state, passing its midpoint up to SWEEP_SHIFT steps off the nominal step), which the expert goes around
(expert.Detour); every row then ends with the sphere's centre at that step (NaN in an episode without it), and
an episode whose arm or bowl touched the sphere counts as failed."""

from __future__ import annotations

from dataclasses import astuple
from typing import Any

import numpy as np

from inspo_bench.core.scene import derive_seed
from inspo_bench.tasks.libero_spatial.expert import Detour, LiberoExpert, Style, Wander, run_expert
from inspo_bench.tasks.libero_spatial.scenes import (
    DEMO_SWEEP,
    INIT_STATES,
    MAX_STEPS,
    NO_OBSTACLE,
    SWEEP_SHIFT,
    TASKS,
    nominal_crossing,
    shared_world,
    sweep_path,
)

CLEAN_SHARE = 0.25  # with --perturb, this share of the episodes runs unperturbed


def demo_episode(seed: int, index: int, perturb: float = 0.0, sweep: float = 0.0) -> dict[str, Any]:
    """Episode `index`; with `perturb` > 0, all but CLEAN_SHARE of the episodes execute the expert's position
    commands with a wander of std perturb * U(0.5, 1) (expert.Wander, its own random stream: the style and
    the expert's own draws are those of the unperturbed episode); `sweep` as in the module's docstring."""
    task, init = index % TASKS, (index // TASKS) % INIT_STATES
    sweep_rng = np.random.default_rng(derive_seed("libero_spatial-demo-sweep", seed, index))
    path = None
    if sweep_rng.random() < sweep:
        shift = float(sweep_rng.uniform(-SWEEP_SHIFT, SWEEP_SHIFT))
        path = sweep_path(nominal_crossing(task, init), *DEMO_SWEEP, shift)
    sim = shared_world(task)
    sim.reset(init, NO_OBSTACLE)
    rng = np.random.default_rng(derive_seed("libero_spatial-demo-expert", seed, index))
    style = Style.sample(rng)
    wander_rng = np.random.default_rng(derive_seed("libero_spatial-demo-wander", seed, index))
    scale = 0.0 if perturb <= 0 or wander_rng.random() < CLEAN_SHARE else perturb * float(wander_rng.uniform(0.5, 1))
    expert: LiberoExpert | Detour = LiberoExpert(style, rng) if path is None else Detour(LiberoExpert(style, rng), path)
    episode = run_expert(sim, expert, MAX_STEPS, perturb=Wander(scale, wander_rng))
    steps = len(episode["state"])
    columns = [np.full((steps, 1), float(task)), episode["state"]]
    if sweep > 0:
        columns.append(np.full((steps, 3), np.nan) if path is None else path.at(np.arange(steps)))
    clearance = expert.clearance if isinstance(expert, Detour) else np.inf
    return {"index": index, "obs": episode["obs"].astype(np.float32), "action": episode["action"].astype(np.float32),
            "state": np.hstack(columns), "success": bool(episode["success"]) and clearance > 0,
            "style": np.array(astuple(style), dtype=np.float64), "task_index": task, "init_state": init,
            **({"wander": scale} if perturb > 0 else {}),
            **({"sweep": path is not None, "clearance": float(clearance)} if sweep > 0 else {})}
