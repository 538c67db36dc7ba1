"""Where a run's scenes come from: the suite's frozen file, or a generated (and cached) scene set."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path

from inspo_bench.core import registry
from inspo_bench.core.errors import UserError
from inspo_bench.core.home import results_dir
from inspo_bench.core.parallel import imap_unordered
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import SuiteSpec, read_scenes, scenes_json

GENERATOR_VERSION = 1  # bump when the cache's layout changes; a task's own generator has its scene_version


def cache_dir() -> Path:
    return Path(os.environ.get("INSPO_SCENE_CACHE") or results_dir() / "scenes")


def frozen_scenes(suite: SuiteSpec, n: int | None = None) -> tuple[list[Scene], str]:
    """The suite's frozen scenes (first n) and an id naming that file's content."""
    if suite.scenes_file is None:
        raise UserError(f"suite '{suite.name}' has no frozen scenes file; pass --scene-seed")
    scenes = read_scenes(suite.scenes_file)
    if n is not None and n > len(scenes):
        raise UserError(f"suite '{suite.name}' has {len(scenes)} frozen scenes, {n} requested")
    digest = hashlib.sha256(suite.scenes_file.read_bytes()).hexdigest()[:16]
    return scenes[: n or len(scenes)], f"frozen:{digest}"


def _generate_one(job: tuple[str, int, int]) -> Scene:
    task, seed, index = job
    return registry.task_package(task).scenes()(seed, index)


def generated_scenes(task: str, seed: int, n: int, workers: int = 1,
                     on_scene: Callable[[Scene], None] | None = None) -> list[Scene]:
    """Scenes 0..n-1 of seed `seed` for `task`, generating only those not cached yet."""
    if n < 1:
        raise UserError("--n/--scenes must be at least 1")
    registry.task_package(task).scenes()  # fail fast on an unknown task or one without a generator
    path = cache_dir() / f"{task}-seed{seed}.json"
    cached = _read_cache(path, task, seed)
    missing = [i for i in range(n) if i not in cached]
    for scene in imap_unordered(_generate_one, [(task, seed, i) for i in missing], workers):
        cached[scene.index] = scene
        _write_cache(path, task, seed, cached)  # progress survives an interruption
        if on_scene is not None:
            on_scene(scene)
    return [cached[i] for i in range(n)]


def _read_cache(path: Path, task: str, seed: int) -> dict[int, Scene]:
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):
        return {}
    if (data.get("generator") != GENERATOR_VERSION or data.get("task") != task or data.get("scene_seed") != seed
            or data.get("scene_version", 1) != registry.task_package(task).scene_version):
        return {}
    try:
        return {int(e["index"]): Scene.from_dict(e) for e in data["scenes"]}
    except (UserError, KeyError, TypeError, ValueError):
        return {}  # a damaged cache is regenerated, never trusted


def _write_cache(path: Path, task: str, seed: int, scenes: dict[int, Scene]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    ordered = [scenes[i] for i in sorted(scenes)]
    body = json.loads(scenes_json(task, seed, ordered))
    body["generator"] = GENERATOR_VERSION
    body["scene_version"] = registry.task_package(task).scene_version
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(body, indent=1))
    tmp.replace(path)


MAX_SCENE_SEED = 2**32  # a scene set's seed: what numpy's and the database's integers both hold


def check_scene_seed(seed: object, flag: str = "--scene-seed") -> None:
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < MAX_SCENE_SEED:
        raise UserError(f"{flag} must be an integer from 0 to {MAX_SCENE_SEED - 1}, got {seed!r}")


def suite_scenes(suite: SuiteSpec, n: int | None, scene_seed: int | None,
                 workers: int = 1) -> tuple[list[Scene], str]:
    """Scenes for a run: frozen unless a scene seed is given; returns (scenes, scene-set id)."""
    if scene_seed is None:
        return frozen_scenes(suite, n or suite.n_scenes)
    check_scene_seed(scene_seed)
    scenes = generated_scenes(suite.task, scene_seed, n or suite.n_scenes, workers)
    return scenes, generated_set_id(suite.task, scene_seed)


def generated_set_id(task: str, seed: int) -> str:
    """The id a generated scene set goes by in a run's config: a newer scene generator makes other runs (a
    version-1 generator keeps the id it always had, so runs before versions existed still resume)."""
    version = registry.task_package(task).scene_version
    return f"seed:{seed}:g{GENERATOR_VERSION}" + (f":v{version}" if version > 1 else "")
