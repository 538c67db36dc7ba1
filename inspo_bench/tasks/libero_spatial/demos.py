"""One LIBERO-Spatial expert demonstration: episode i is task i % 10 from its official initial state
(i // 10) % 50, so any first 10k episodes cover the tasks evenly; the expert's style is derived from the seed.

A stored state row is the task's index followed by the MuJoCo state (time, qpos, qvel), so that a row alone
says which world to restore it in (`LiberoSpatialTask.restore`)."""

from __future__ import annotations

from dataclasses import astuple
from typing import Any

import numpy as np

from inspo_bench.spec import derive_seed
from inspo_bench.tasks.libero_spatial.expert import LiberoExpert, Style, Wander, run_expert
from inspo_bench.tasks.libero_spatial.scenes import INIT_STATES, MAX_STEPS, NO_OBSTACLE, TASKS, shared_world

CLEAN_SHARE = 0.25  # with --perturb, this share of the episodes runs unperturbed


def demo_episode(seed: int, index: int, perturb: float = 0.0) -> dict[str, Any]:
    """Episode `index`; with `perturb` > 0, all but CLEAN_SHARE of the episodes execute the expert's position
    commands with a wander of std perturb * U(0.5, 1) (expert.Wander, its own random stream: the style and
    the expert's own draws are those of the unperturbed episode)."""
    task, init = index % TASKS, (index // TASKS) % INIT_STATES
    sim = shared_world(task)
    sim.reset(init, NO_OBSTACLE)
    rng = np.random.default_rng(derive_seed("libero_spatial-demo-expert", seed, index))
    style = Style.sample(rng)
    wander_rng = np.random.default_rng(derive_seed("libero_spatial-demo-wander", seed, index))
    scale = 0.0 if perturb <= 0 or wander_rng.random() < CLEAN_SHARE else perturb * float(wander_rng.uniform(0.5, 1))
    episode = run_expert(sim, LiberoExpert(style, rng), MAX_STEPS, perturb=Wander(scale, wander_rng))
    states = np.hstack([np.full((len(episode["state"]), 1), float(task)), episode["state"]])
    return {"index": index, "obs": episode["obs"].astype(np.float32), "action": episode["action"].astype(np.float32),
            "state": states, "success": bool(episode["success"]),
            "style": np.array(astuple(style), dtype=np.float64), "task_index": task, "init_state": init,
            **({"wander": scale} if perturb > 0 else {})}
