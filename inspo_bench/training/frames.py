"""Demonstration observations re-rendered from the stored simulator states, cached on disk.

The demonstration datasets keep every step's full simulator state, so an image suite's observations
(cameras and the state features beside them) are rendered here once per (suite, dataset) and never
committed: `inspo-bench render-demos --suite pusht_image`, or the first training run that needs them.
The task renders them itself (its optional `restore(state)` then its own `observation()`), so a
training frame is exactly what the policy sees during evaluation. One .npy per feature, memory-mapped; a
language feature (an instruction) is stored as each row's index into the texts listed in meta.json.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib.format import open_memmap

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature, describe
from inspo_bench.core.home import results_dir
from inspo_bench.core.parallel import imap_unordered
from inspo_bench.core.spec import SuiteSpec, load_suite
from inspo_bench.core.task import GroupedRendering, Restorable
from inspo_bench.store.demos import episode_bounds

MAX_BYTES = 2 * 1024**3  # a cache larger than this is refused: shrink the dataset or the images
CHUNK = 500  # states per rendering job
_TASKS: dict[str, Any] = {}  # one task per worker process and suite


def cache_root() -> Path:
    return Path(os.environ.get("INSPO_DEMO_FRAMES") or results_dir() / "cache" / "demo_frames")


def cache_dir(suite: SuiteSpec, states_digest: str, every: int = 1) -> Path:
    return cache_root() / (f"{suite.name}-{states_digest[:16]}" + (f"-every{every}" if every > 1 else ""))


def states_digest(dataset: Path) -> str:
    """The sha256 of a dataset's stored simulator states and episode ends: all its frames depend on, so a
    dataset whose actions alone change (relabelled) keeps its rendered frames."""
    try:
        with np.load(dataset) as data:
            if "state" not in data:
                raise UserError(f"dataset {dataset} keeps no simulator states to render from")
            digest = hashlib.sha256()
            for array in (np.ascontiguousarray(data["state"]), np.ascontiguousarray(data["episode_ends"])):
                digest.update(f"{array.dtype.str}{array.shape}".encode())
                digest.update(array.tobytes())
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise UserError(f"dataset {dataset} cannot be read: {exc}") from None
    return digest.hexdigest()


def rendered_rows(episode_ends: np.ndarray, every: int) -> np.ndarray:
    """The dataset rows a cache with `every` holds: each episode's first step and every `every`-th after it
    (all rows for 1), so windows observing one step can train on the rendered ones alone."""
    if every < 1:
        raise UserError(f"--frame-every must be at least 1, got {every}")
    return np.concatenate([np.arange(a, b, every) for a, b in episode_bounds(episode_ends)])


def _render_chunk(job: tuple[str, np.ndarray, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    suite_name, states, rows = job
    if suite_name not in _TASKS:
        _TASKS[suite_name] = load_suite(suite_name).make_task()
    task = _TASKS[suite_name]
    frames: dict[str, list[np.ndarray]] = {f.name: [] for f in task.features}
    for state in states:
        task.restore(state)
        for name, value in task.observation().items():
            frames[name].append(value)
    return rows, {name: np.stack(values) for name, values in frames.items()}


def _text_rows(known: list[str], values: np.ndarray) -> np.ndarray:
    """A language feature's strings as indices into `known` (extended with any new one): a task has a few
    instructions, so each row stores two bytes instead of its text."""
    for text in values:
        if str(text) not in known:
            known.append(str(text))
    return np.array([known.index(str(text)) for text in values], dtype=np.int16)


def _meta(suite: SuiteSpec, features: Sequence[Feature], digest: str) -> dict[str, Any]:
    """What a cache's frames depend on besides the rows: a cache recording anything else is stale (drawn again)."""
    return {"suite": suite.name, "states_sha256": digest, "features": describe(features),
            "render_version": suite.package().render_version}


def cached(suite: SuiteSpec, features: Sequence[Feature], digest: str,
           every: int = 1) -> dict[str, np.ndarray] | None:
    """The cached frames of this suite and dataset (memory-mapped), one per rendered row (all rows, or
    those of `rendered_rows` for `every` > 1), or None when absent or stale."""
    folder = cache_dir(suite, digest, every)
    try:
        meta = json.loads((folder / "meta.json").read_text())
        expected = _meta(suite, features, digest)
        if {k: meta.get(k) for k in expected} != expected:
            return None
        found = {name: np.load(folder / f"{name}.npy", mmap_mode="r") for name in meta["shapes"]}
        for name, texts in meta.get("texts", {}).items():  # a language feature: each row's index into its texts
            found[name] = np.asarray(texts)[np.asarray(found[name])]
        return found
    except (OSError, ValueError, KeyError):
        return None


def check_renderable(suite: SuiteSpec, features: Sequence[Feature] | None = None) -> None:
    """Refuse a suite whose observation (its task's `features`, built if not given) the demonstrations already
    store row by row (one state vector)."""
    if stores_observations(suite.make_task().features if features is None else features):
        raise UserError(f"suite '{suite.name}' observes state vectors, which the demonstrations already hold; "
                        f"render an image suite (e.g. {suite.name}_image)")


def stores_observations(features: Sequence[Feature]) -> bool:
    """Whether the demonstrations' rows are this observation: one state vector. Any other (images, or
    LIBERO's state beside its instruction, whose rows are simulator states) is rendered from the rows."""
    return len(features) == 1 and features[0].kind == "state"


def render_demos(suite: SuiteSpec, dataset: Path, workers: int = 2,
                 on_progress: Callable[[int, int], None] | None = None, every: int = 1,
                 digest: str | None = None) -> dict[str, Any]:
    """Render the stored states of `dataset` (every one, or each episode's every `every`-th) as `suite`
    observes them; returns the cache's meta record. `digest`: the dataset's `states_digest`, if known."""
    task = suite.make_task()
    check_renderable(suite, task.features)
    digest = digest or states_digest(dataset)
    if not isinstance(task, Restorable):
        raise UserError(f"task '{suite.task}' cannot restore a stored state, so its demonstrations cannot be rendered")
    with np.load(dataset) as data:
        states = np.asarray(data["state"])[rendered_rows(np.asarray(data["episode_ends"]), every)]
    total = len(states)
    shapes = {f.name: (f.shape, np.dtype(f.dtype)) if f.kind != "language" else ((), np.dtype(np.int16))
              for f in task.features}
    texts: dict[str, list[str]] = {f.name: [] for f in task.features if f.kind == "language"}
    size = total * sum(int(np.prod(shape)) * dtype.itemsize for shape, dtype in shapes.values())
    if size > MAX_BYTES:
        raise UserError(f"rendering {total} frames of {describe(task.features)} takes {size / 1e9:.1f} GB, over the "
                        f"{MAX_BYTES / 1e9:.1f} GB cache limit (render every K-th step: --frame-every K)")
    folder = cache_dir(suite, digest, every)
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    arrays = {name: open_memmap(tmp / f"{name}.npy", mode="w+", dtype=dtype, shape=(total, *shape))
              for name, (shape, dtype) in shapes.items()}
    start, done = time.perf_counter(), 0
    # A multi-world task (LIBERO: one world per task) renders its rows grouped by world, so a job seldom
    # switches between worlds; the frames land in dataset order all the same.
    order = np.argsort([task.render_group(state) for state in states], kind="stable") \
        if isinstance(task, GroupedRendering) else np.arange(total)
    jobs = [(suite.name, states[order[i:i + CHUNK]], order[i:i + CHUNK]) for i in range(0, total, CHUNK)]
    for rows, chunk in imap_unordered(_render_chunk, jobs, workers):
        for name, values in chunk.items():
            arrays[name][rows] = _text_rows(texts[name], values) if name in texts else values
        done += len(next(iter(chunk.values())))
        if on_progress is not None:
            on_progress(done, total)
    for array in arrays.values():
        array.flush()
    seconds = time.perf_counter() - start
    meta = {**_meta(suite, task.features, digest), "dataset": dataset.name, "frames": total, "every": every,
            "seconds": round(seconds, 1), "frames_per_s": round(total / seconds, 1), "workers": workers, "bytes": size,
            "shapes": {name: list(shape) for name, (shape, _) in shapes.items()}, **({"texts": texts} if texts else {})}
    (tmp / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    shutil.rmtree(folder, ignore_errors=True)
    tmp.replace(folder)
    return meta


def demo_frames(suite: SuiteSpec, features: Sequence[Feature], dataset: Path,
                workers: int = 2, every: int = 1) -> dict[str, np.ndarray]:
    """The suite's observation of the rendered dataset rows, rendered first if the cache lacks them."""
    digest = states_digest(dataset)
    found = cached(suite, features, digest, every)
    if found is None:
        render_demos(suite, dataset, workers, every=every, digest=digest)
        found = cached(suite, features, digest, every)
    if found is None:
        raise UserError(f"rendered demonstration frames in {cache_dir(suite, digest, every)} could not be read back")
    return found
