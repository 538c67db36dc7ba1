"""Expert demonstration datasets: episodes in parallel, stored as one npz (concatenated + episode_ends).

Arrays: obs (N, D) policy observations, action (N, A) the expert's commands, state (N, S) full simulator
states (so images can be re-rendered later), episode_ends (E,) exclusive end indices, and per-episode
index, coverage/score and success. Only successful episodes are kept for imitation; the attempted
count and success rate are stored beside them.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from inspo_bench.core.errors import UserError
from inspo_bench.core.parallel import imap_unordered
from inspo_bench.core.registry import task_package


def episode_bounds(ends: np.ndarray) -> np.ndarray:
    """(first row, one past the last) of each episode in a dataset's concatenated arrays, from its
    `episode_ends`: (n, 2)."""
    ends = np.asarray(ends, dtype=np.int64)
    return np.stack([np.concatenate([[0], ends[:-1]]), ends], axis=1)


Options = dict[str, float]  # the expert's options by name (perturb, sweep); 0 means off


def _options(perturb: float, sweep: float) -> Options:
    return {"perturb": perturb, "sweep": sweep}


def _episode(job: tuple[str, int, int, Options]) -> dict[str, Any]:
    task, seed, index, options = job
    episode = task_package(task).demos()
    given = {name: value for name, value in options.items() if value > 0}
    return episode(seed, index, **given)  # a task's expert need not take the options it is not given


def check_request(task: str, episodes: int, workers: int, perturb: float = 0.0, sweep: float = 0.0) -> None:
    episode = task_package(task).demos()  # one line for an unknown task or one without an expert
    if episodes < 1 or workers < 1:
        raise UserError("--episodes and --workers must be at least 1")
    if not perturb >= 0:
        raise UserError(f"--perturb must be >= 0, got {perturb}")
    if not 0 <= sweep <= 1:
        raise UserError(f"--sweep is a share of the episodes, between 0 and 1, got {sweep}")
    takes = inspect.signature(episode).parameters
    for name, value in _options(perturb, sweep).items():
        if value > 0 and name not in takes:
            raise UserError(f"{task}'s expert takes no --{name} (LIBERO-Spatial's does)")


CORE = ("index", "obs", "action", "state", "success")  # every episode has these; any other key is per-episode


def _part_path(parts: Path, index: int) -> Path:
    return parts / f"{index:06d}.npz"


def _save_part(parts: Path, task: str, seed: int, options: Options, ep: dict[str, Any]) -> None:
    """One finished episode on disk (written whole, then renamed), so an interrupted run loses only the
    episodes in flight."""
    path = _part_path(parts, ep["index"])
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, **ep, part_task=np.array(task), part_seed=np.array(seed),
             **{f"part_{name}": np.array(value) for name, value in options.items()})
    tmp.replace(path)


def _load_parts(parts: Path, task: str, seed: int, options: Options, episodes: int) -> dict[int, dict[str, Any]]:
    """The episodes an earlier, interrupted run of the same request finished (others are ignored)."""
    found: dict[int, dict[str, Any]] = {}
    for path in sorted(parts.glob("[0-9]*.npz")):
        try:
            with np.load(path) as data:
                ep = {key: data[key] if data[key].ndim else data[key].item() for key in data.files}
        except (OSError, ValueError, EOFError):
            continue  # a part cut off mid-write is simply played again
        recorded = {name: float(ep.pop(f"part_{name}", 0.0)) for name in options}  # a part from before an option: 0
        same = ep.pop("part_task") == task and ep.pop("part_seed") == seed and recorded == options
        if same and 0 <= ep["index"] < episodes:
            found[int(ep["index"])] = ep
    return found


def generate(task: str, episodes: int, seed: int, workers: int, out: Path,
             on_episode: Callable[[dict[str, Any]], None] | None = None, perturb: float = 0.0,
             sweep: float = 0.0) -> dict[str, Any]:
    """Run `episodes` expert episodes and write the successful ones to `out`; returns the summary.

    Each finished episode is kept beside `out` (OUT.parts/) until the dataset is written, and a rerun of the
    same command plays only the episodes still missing. `perturb` > 0 perturbs the arm's executed commands
    while the expert's own are recorded, and `sweep` > 0 puts a sweeping sphere in that share of the episodes
    for the expert to go around (a task whose expert supports them: LIBERO-Spatial)."""
    check_request(task, episodes, workers, perturb, sweep)
    start = time.perf_counter()
    parts = out.with_name(out.name + ".parts")
    parts.mkdir(parents=True, exist_ok=True)
    options = _options(perturb, sweep)
    finished = _load_parts(parts, task, seed, options, episodes)
    for ep in finished.values():
        if on_episode is not None:
            on_episode(ep)
    todo = [(task, seed, i, options) for i in range(episodes) if i not in finished]
    for ep in imap_unordered(_episode, todo, workers):
        _save_part(parts, task, seed, options, ep)
        finished[ep["index"]] = ep
        if on_episode is not None:
            on_episode(ep)
    done = [finished[i] for i in range(episodes)]
    seconds = time.perf_counter() - start
    kept = [ep for ep in done if ep["success"]]
    if not kept:
        raise UserError(f"the {task} expert solved none of the {episodes} episodes: nothing to write")
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez_compressed(
        tmp,
        obs=np.concatenate([ep["obs"] for ep in kept]), action=np.concatenate([ep["action"] for ep in kept]),
        state=np.concatenate([ep["state"] for ep in kept]),
        episode_ends=np.cumsum([len(ep["action"]) for ep in kept]),
        episode_index=np.array([ep["index"] for ep in kept]),
        **{key: np.array([ep[key] for ep in kept]) for key in kept[0] if key not in CORE},
        attempted=np.array(episodes), seed=np.array(seed), task=np.array(task), seconds=np.array(seconds),
        perturb=np.array(perturb), **({"sweep_share": np.array(sweep)} if sweep > 0 else {}),
    )
    tmp.replace(out)
    for path in parts.glob("*.npz"):
        path.unlink()
    parts.rmdir()
    return {"attempted": episodes, "succeeded": len(kept), "rate": len(kept) / episodes, "seconds": seconds,
            "steps": int(sum(len(ep["action"]) for ep in kept)), "path": str(out)}
