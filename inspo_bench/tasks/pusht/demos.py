"""One Push-T expert demonstration from a seed (start state and expert randomness both derived)."""

from __future__ import annotations

from typing import Any

import numpy as np

from inspo_bench.core.scene import derive_seed
from inspo_bench.tasks.pusht.expert import PushTExpert, run_expert
from inspo_bench.tasks.pusht.scenes import MAX_STEPS, random_start
from inspo_bench.tasks.pusht.sim import PushTSim


def demo_episode(seed: int, index: int) -> dict[str, Any]:
    rng = np.random.default_rng(derive_seed("pusht-demo-start", seed, index))
    sim = PushTSim()
    sim.reset(random_start(rng))
    episode = run_expert(sim, PushTExpert(derive_seed("pusht-demo-expert", seed, index)), MAX_STEPS)
    return {"index": index, "obs": episode["obs"].astype(np.float32), "action": episode["action"].astype(np.float32),
            "state": episode["state"], "coverage": float(episode["coverage"]),
            "success": bool(episode["coverage"] > 0.95)}
