"""Expert demonstration datasets: episodes in parallel, stored as one npz (concatenated + episode_ends).

Arrays: obs (N, D) policy observations, action (N, A) the expert's commands, state (N, S) full simulator
states (so images can be re-rendered later), episode_ends (E,) exclusive end indices, and per-episode
index, coverage/score and success. Only successful episodes are kept for imitation; the attempted
count and success rate are stored beside them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from inspo_bench.errors import UserError
from inspo_bench.parallel import imap_unordered
from inspo_bench.registry import task_package


def _episode(job: tuple[str, int, int]) -> dict[str, Any]:
    task, seed, index = job
    return task_package(task).demos()(seed, index)


def check_request(task: str, episodes: int, workers: int) -> None:
    task_package(task).demos()  # one line for an unknown task or one without an expert
    if episodes < 1 or workers < 1:
        raise UserError("--episodes and --workers must be at least 1")


def generate(task: str, episodes: int, seed: int, workers: int, out: Path,
             on_episode: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run `episodes` expert episodes and write the successful ones to `out`; returns the summary."""
    check_request(task, episodes, workers)
    start = time.perf_counter()
    done: list[dict[str, Any]] = []
    for ep in imap_unordered(_episode, [(task, seed, i) for i in range(episodes)], workers):
        done.append(ep)
        if on_episode is not None:
            on_episode(ep)
    done.sort(key=lambda ep: ep["index"])
    seconds = time.perf_counter() - start
    kept = [ep for ep in done if ep["success"]]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez_compressed(
        tmp,
        obs=np.concatenate([ep["obs"] for ep in kept]), action=np.concatenate([ep["action"] for ep in kept]),
        state=np.concatenate([ep["state"] for ep in kept]),
        episode_ends=np.cumsum([len(ep["action"]) for ep in kept]),
        episode_index=np.array([ep["index"] for ep in kept]),
        **{key: np.array([ep[key] for ep in kept]) for key in ("coverage", "style") if key in kept[0]},
        attempted=np.array(episodes), seed=np.array(seed), task=np.array(task), seconds=np.array(seconds),
    )
    tmp.replace(out)
    return {"attempted": episodes, "succeeded": len(kept), "rate": len(kept) / episodes, "seconds": seconds,
            "steps": int(sum(len(ep["action"]) for ep in kept)), "path": str(out)}
