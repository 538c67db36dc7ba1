"""A run: resolve its scenes, find or create its database row, play the missing episodes, write rows.

Re-running the same command resumes: the run is found by its config hash and finished scenes are
skipped. Only this (driver) process writes, one transaction per episode.
"""

from __future__ import annotations

import contextlib
import statistics
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import torch
from sqlalchemy.engine import Engine
from sqlalchemy.exc import SQLAlchemyError

from inspo_bench import db, provenance
from inspo_bench.device import CPU
from inspo_bench.episode import EpisodeResult
from inspo_bench.errors import UserError
from inspo_bench.identity import stored_upgrade
from inspo_bench.parallel import imap_unordered
from inspo_bench.scenestore import suite_scenes
from inspo_bench.spec import Scene, config_hash, load_suite
from inspo_bench.worker import EPISODE_THREADS, Recipe, Worker, init_worker, play_in_worker, run_config

EXECUTORS = ("local", "ray")


def episode_values(result: EpisodeResult) -> dict[str, Any]:
    plan = result.plan_s
    return {
        "scene_index": result.scene_index, "seed": result.seed, "status": result.status,
        "score": result.score if result.status == "done" else None,
        "task_score": result.task_score, "success": result.success, "task_success": result.task_success,
        "violated": result.violated, "violation_steps": result.violation_steps, "steps": result.steps,
        "control_steps": result.control_steps,
        "plan_s_mean": statistics.fmean(plan) if plan else None,
        "plan_s_std": statistics.pstdev(plan) if len(plan) > 1 else (0.0 if plan else None),
        "wall_s": result.wall_s, "error": result.error, "extra": result.extra,
    }


@dataclass
class RunSummary:
    run_id: int
    planned: int
    skipped: int
    played: int
    failed: int


def run_suite(suite_name: str, steerer: str, params: dict[str, Any], policy: str | None, n_scenes: int | None,
              scene_seed: int | None, workers: int, nominal: bool, db_url: str | None,
              on_start: Callable[[int, int], None] | None = None,
              on_episode: Callable[[EpisodeResult], None] | None = None, nfe: int | None = None,
              executor: str = "local", ray_address: str | None = None, fast: bool = False,
              device: str = CPU) -> RunSummary:
    """Run (or resume) one configuration over its scenes; returns what was done.

    `executor` says where episodes play ('local': this process or a local process pool; 'ray': actors
    on a Ray cluster). It never changes results, so it is not part of the run's identity.
    """
    if workers < 1:
        raise UserError("--workers must be at least 1")
    if executor not in EXECUTORS:
        raise UserError(f"--executor must be one of {', '.join(EXECUTORS)}, got '{executor}'")
    suite = load_suite(suite_name)
    if nfe is not None and (not isinstance(nfe, int) or isinstance(nfe, bool) or nfe < 1):
        raise UserError(f"--nfe must be a positive integer, got {nfe!r}")
    recipe = Recipe(str(suite.path), steerer, params, policy, nominal, nfe, fast, device)
    torch.set_num_threads(EPISODE_THREADS)
    worker = Worker(recipe)  # validates names, parameters and the checkpoint before anything is written
    scenes, scene_set = suite_scenes(suite, n_scenes, scene_seed, workers)
    config = run_config(worker, scene_set, scene_seed)
    url = db.resolve_url(db_url)
    engine = db.open_db(url)
    try:
        run = db.get_or_create_run(engine, config_hash(config), _run_fields(worker, config, scene_seed),
                                   stored_upgrade(worker.steerer))
        done = db.finished_scenes(engine, run.id)
    except SQLAlchemyError as exc:
        raise db.db_error(exc, url) from None
    todo = [s for s in scenes if s.index not in done]
    if on_start is not None:
        on_start(run.id, len(todo))
    results = _results(worker, recipe, todo, workers, executor, ray_address)
    failed = _write_all(engine, url, run.id, results, on_episode)
    _finish(engine, url, run.id, {s.index for s in scenes})
    return RunSummary(run.id, len(scenes), len(scenes) - len(todo), len(todo), failed)


def _run_fields(worker: Worker, config: dict[str, Any], scene_seed: int | None) -> dict[str, Any]:
    return {
        "suite": worker.suite.name, "steerer": worker.steerer_id, "params": config["params"],
        "policy": worker.policy_name, "checkpoint_sha256": worker.policy.digest,
        "nominal": worker.recipe.nominal, "scene_seed": scene_seed, "nfe": worker.policy.nfe,
        "obs": worker.suite.obs, "config": config, "git_rev": provenance.git_rev(),
        "versions": provenance.versions(), "host": provenance.host(), "status": "running",
    }


def _results(worker: Worker, recipe: Recipe, todo: list[Scene], workers: int, executor: str,
             ray_address: str | None) -> Iterator[EpisodeResult]:
    if executor == "ray":
        from inspo_bench.ray_executor import play_on_ray

        return play_on_ray(recipe, todo, workers, ray_address, EPISODE_THREADS)
    if workers == 1:
        return (worker.play(scene) for scene in todo)
    return imap_unordered(play_in_worker, todo, workers, init_worker, (recipe, EPISODE_THREADS))


def _write_all(engine: Engine, url: str, run_id: int, results: Iterator[EpisodeResult],
               on_episode: Callable[[EpisodeResult], None] | None) -> int:
    failed = 0
    try:
        for result in results:
            try:
                db.write_episode(engine, run_id, episode_values(result))
            except SQLAlchemyError as exc:
                raise db.db_error(exc, url) from None
            failed += result.status == "failed"
            if on_episode is not None:
                on_episode(result)
    except KeyboardInterrupt:
        _mark(engine, run_id, "interrupted")
        raise
    return failed


def _mark(engine: Engine, run_id: int, status: str) -> None:
    with contextlib.suppress(SQLAlchemyError):  # the episodes are safe; the next run fixes a stale status
        db.set_run_status(engine, run_id, status)


def _finish(engine: Engine, url: str, run_id: int, planned: set[int]) -> None:
    try:
        complete = planned <= db.finished_scenes(engine, run_id)
        db.set_run_status(engine, run_id, "finished" if complete else "incomplete")
    except SQLAlchemyError as exc:
        raise db.db_error(exc, url) from None
