"""How training judges a policy: the unsteered policy's mean task score on obstacle-free held-out starts."""

from __future__ import annotations

import statistics
from typing import Any

import numpy as np
import torch

from inspo_bench.core import registry
from inspo_bench.core.device import CPU_DEVICE
from inspo_bench.core.scene import Scene, derive_seed
from inspo_bench.core.spec import load_suite
from inspo_bench.engine.episode import play_episode
from inspo_bench.steer.none import NoSteerer


def heldout_scenes(task: str, n: int) -> list[Scene]:
    """Obstacle-free starts drawn apart from demonstrations and benchmark scenes."""
    random_start = registry.task_package(task).random_start()  # one line for a task without held-out starts
    scenes = []
    for i in range(n):
        start = random_start(np.random.default_rng(derive_seed(f"{task}-heldout", i)))
        scenes.append(Scene(i, derive_seed(f"{task}-heldout-noise", i), tuple(float(v) for v in start), ()))
    return scenes


def evaluate_policy(policy: Any, suite_name: str, scenes: list[Scene], device: torch.device = CPU_DEVICE) -> float:
    """Mean task score of the unsteered policy (on `device`) over obstacle-free scenes."""
    suite = load_suite(suite_name)
    task = suite.make_task()
    results = [play_episode(task, policy, NoSteerer(), s, suite, nominal=True, device=device) for s in scenes]
    failed = [r.error for r in results if r.status != "done"]
    if failed:
        raise RuntimeError(f"evaluation episode failed: {failed[0]}")
    return statistics.fmean(r.task_score for r in results)
