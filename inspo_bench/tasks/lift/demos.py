"""One Lift expert demonstration from a seed: the block's start pose and the expert's style both derived."""

from __future__ import annotations

from dataclasses import astuple
from typing import Any

import numpy as np

from inspo_bench.core.scene import derive_seed
from inspo_bench.tasks.lift.expert import LiftExpert, Style, run_expert
from inspo_bench.tasks.lift.scenes import MAX_STEPS, NO_OBSTACLE, random_start, shared_sim


def demo_episode(seed: int, index: int) -> dict[str, Any]:
    start = random_start(np.random.default_rng(derive_seed("lift-demo-start", seed, index)))
    sim = shared_sim()
    sim.reset(start[:2], start[2], NO_OBSTACLE)
    style = Style.sample(np.random.default_rng(derive_seed("lift-demo-expert", seed, index)))
    episode = run_expert(sim, LiftExpert(style), MAX_STEPS)
    return {"index": index, "obs": episode["obs"].astype(np.float32), "action": episode["action"].astype(np.float32),
            "state": episode["state"], "success": bool(episode["success"]),
            "style": np.array(astuple(style), dtype=np.float64)}
