"""A run: resolve its scenes, find or create its database row, play the missing episodes, write rows.

Re-running the same command resumes: the run is found by its config hash and finished scenes are
skipped. Only this (driver) process writes, one transaction per episode.
"""

from __future__ import annotations

import contextlib
import statistics
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import torch
from sqlalchemy.engine import Engine
from sqlalchemy.exc import SQLAlchemyError

from inspo_bench.core import provenance
from inspo_bench.core.device import CPU
from inspo_bench.core.errors import UserError
from inspo_bench.core.parallel import imap_unordered
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import config_hash, load_suite
from inspo_bench.core.steerer import traits
from inspo_bench.engine.episode import EpisodeResult
from inspo_bench.engine.worker import EPISODE_THREADS, Recipe, Worker, init_worker, play_in_worker, run_config
from inspo_bench.store import db
from inspo_bench.store.identity import stored_upgrade
from inspo_bench.store.scenestore import suite_scenes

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
    complete: bool = True  # every planned scene has a finished episode


@dataclass
class PreparedRun:
    """A run checked in full (names, numbers, policy, scenes, database URL) and not yet written anywhere;
    without its worker (a sweep checks every run first and keeps no simulator alive meanwhile)."""

    recipe: Recipe
    scenes: list[Scene]
    config: dict[str, Any]
    fields: dict[str, Any]
    upgrade: Any
    url: str
    worker: Worker | None = None

    @property
    def label(self) -> str:
        return f"{self.fields['suite']} / {self.fields['steerer']}"


def prepare_run(suite_name: str, steerer: str, params: dict[str, Any], policy: str | None, n_scenes: int | None,
                scene_seed: int | None, workers: int, nominal: bool, db_url: str | None, nfe: int | None = None,
                executor: str = "local", fast: bool = False, device: str = CPU,
                keep_worker: bool = True, open_database: bool = True) -> PreparedRun:
    """Everything `run_suite` checks before its first write; a mistake is a UserError and nothing is stored."""
    if workers < 1:
        raise UserError("--workers must be at least 1")
    if executor not in EXECUTORS:
        raise UserError(f"--executor must be one of {', '.join(EXECUTORS)}, got '{executor}'")
    if n_scenes is not None and (isinstance(n_scenes, bool) or not isinstance(n_scenes, int) or n_scenes < 1):
        raise UserError(f"--n-scenes must be a positive integer, got {n_scenes!r}")
    suite = load_suite(suite_name)
    if nfe is not None and (not isinstance(nfe, int) or isinstance(nfe, bool) or nfe < 1):
        raise UserError(f"--nfe must be a positive integer, got {nfe!r}")
    recipe = Recipe(str(suite.path), steerer, params, policy, nominal, nfe, fast, device)
    torch.set_num_threads(EPISODE_THREADS)
    worker = Worker(recipe)  # validates names, parameters and the checkpoint before anything is written
    check_memory(worker, workers)
    scenes, scene_set = suite_scenes(suite, n_scenes, scene_seed, workers)
    config = run_config(worker, scene_set, scene_seed)
    url = db.resolve_url(db_url)
    if open_database:  # a bad URL or an unwritable place is found now, before any run of a sweep plays
        db.open_db(url)
    return PreparedRun(recipe, scenes, config, _run_fields(worker, config, scene_seed), stored_upgrade(worker.steerer),
                       url, worker if keep_worker else None)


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
    prepared = prepare_run(suite_name, steerer, params, policy, n_scenes, scene_seed, workers, nominal, db_url, nfe,
                           executor, fast, device)
    return play_prepared(prepared, workers, on_start, on_episode, executor, ray_address)


# Copies of a sampled population a planning call holds at once, at the least: the noise, its gradient, the
# chunks and theirs, the optimizer's candidates and the rollout's features. The network's own activations come
# on top, so the estimate is a lower bound: a population it refuses can never fit.
POPULATION_COPIES = 8


def check_memory(worker: Worker, workers: int) -> None:
    """Refuse a particle count or batch whose population alone cannot fit in this machine's free memory."""
    name = traits(worker.steerer).population
    size = worker.steerer.params().get(name) if name else None
    available = provenance.available_memory()
    if not isinstance(size, int) or available is None:
        return
    hz = worker.suite.horizons
    need = size * hz.predict * worker.task.action_dim * 4 * POPULATION_COPIES * workers
    if need > available:
        raise UserError(f"--{name} {size}: the population alone needs at least {need / 2**30:.1f} GiB with "
                        f"--workers {workers} (network activations not counted); {available / 2**30:.1f} GiB "
                        "of memory is free here")


def stored_progress(prepared: PreparedRun) -> tuple[int | None, int]:
    """(run id, finished episodes) of the stored run this one would resume, read without writing anything;
    (None, 0) for a run not stored yet."""
    try:
        engine = db.open_existing(prepared.url)
    except UserError:  # no database yet: every run is new
        return None, 0
    run_id = db.find_run(engine, config_hash(prepared.config))
    return run_id, len(db.finished_scenes(engine, run_id) & {s.index for s in prepared.scenes}) if run_id else 0


def play_prepared(prepared: PreparedRun, workers: int, on_start: Callable[[int, int], None] | None = None,
                  on_episode: Callable[[EpisodeResult], None] | None = None, executor: str = "local",
                  ray_address: str | None = None) -> RunSummary:
    """Find or create the run's row, take its lease and play its missing episodes, one row per episode."""
    url, scenes = prepared.url, prepared.scenes
    engine = db.open_db(url)
    holder = db.holder_id()
    try:
        run = db.get_or_create_run(engine, config_hash(prepared.config), prepared.fields, prepared.upgrade)
        db.claim_run(engine, run.id, len(scenes), holder)
        done = db.finished_scenes(engine, run.id)
    except SQLAlchemyError as exc:
        raise db.db_error(exc, url) from None
    with _heartbeat(engine, run.id, holder):
        todo = [s for s in scenes if s.index not in done]
        if on_start is not None:
            on_start(run.id, len(todo))
        results = _results(prepared, todo, workers, executor, ray_address)
        failed = _write_all(engine, url, run.id, results, on_episode)
        complete = _finish(engine, url, run.id, {s.index for s in scenes})
    return RunSummary(run.id, len(scenes), len(scenes) - len(todo), len(todo), failed, complete)


@contextlib.contextmanager
def _heartbeat(engine: Engine, run_id: int, holder: str) -> Iterator[None]:
    """Renew the run's lease every HEARTBEAT_S while the block plays; give it up when the block ends."""
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(db.HEARTBEAT_S):
            with contextlib.suppress(SQLAlchemyError):  # a missed beat only risks a late 'stale'
                db.renew_lease(engine, run_id, holder)

    thread = threading.Thread(target=beat, name=f"lease-run-{run_id}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=5)
        with contextlib.suppress(SQLAlchemyError):
            db.release_run(engine, run_id, holder)


def _run_fields(worker: Worker, config: dict[str, Any], scene_seed: int | None) -> dict[str, Any]:
    return {
        "suite": worker.suite.name, "steerer": worker.steerer_id, "params": config["params"],
        "policy": worker.policy_name, "checkpoint_sha256": worker.policy.digest,
        "nominal": worker.recipe.nominal, "scene_seed": scene_seed, "nfe": worker.policy.nfe,
        "obs": worker.suite.obs, "config": config, "git_rev": provenance.git_rev(),
        "versions": provenance.versions(), "host": provenance.host(), "status": "running",
    }


def _results(prepared: PreparedRun, todo: list[Scene], workers: int, executor: str,
             ray_address: str | None) -> Iterator[EpisodeResult]:
    """The episodes' results as they finish; only a serial local run plays in this process (with the worker
    the checks built, or one built now for a run of a sweep)."""
    recipe = prepared.recipe
    if executor == "ray":
        from inspo_bench.engine.ray_executor import play_on_ray

        return play_on_ray(recipe, todo, workers, ray_address, EPISODE_THREADS)
    if workers == 1:
        worker = prepared.worker or Worker(recipe)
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


def _finish(engine: Engine, url: str, run_id: int, planned: set[int]) -> bool:
    try:
        complete = planned <= db.finished_scenes(engine, run_id)
        db.set_run_status(engine, run_id, "finished" if complete else "incomplete")
    except SQLAlchemyError as exc:
        raise db.db_error(exc, url) from None
    return complete
