"""Episodes on a Ray cluster: one actor per worker keeps task, policy and steerer loaded.

`--executor ray` connects to `--ray-address` (or RAY_ADDRESS; `auto` finds a running cluster) and
otherwise starts a local Ray instance for the run. Each actor plays one episode at a time and is
handed the next scene as soon as it returns one, so a slow episode never holds up the others. A lost
actor (its process died, its node went away) is restarted and its episode retried, up to
MAX_RETRIES times; after that the episode becomes a 'failed' row and the run goes on. Results stream
back to the driver, which alone writes rows, so the database sees exactly what a local run writes.
"""

from __future__ import annotations

import logging
import os
from collections import deque
from collections.abc import Iterator
from typing import Any

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.scene import Scene
from inspo_bench.engine.episode import EpisodeResult

MAX_RETRIES = 3


class EpisodeActor:
    """A Ray actor: built once (as a local worker process is), then plays scenes."""

    def __init__(self, recipe: Any, threads: int) -> None:
        from inspo_bench.engine.worker import Worker

        torch.set_num_threads(threads)
        self.worker = Worker(recipe)

    def play(self, scene: Scene) -> EpisodeResult:
        return self.worker.play(scene)


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise UserError("--executor ray needs Ray: pip install 'inspo-bench[ray]'") from None
    return ray


def _connect(ray: Any, address: str | None, workers: int) -> bool:
    """Join the cluster (or start a local one); True when this call started Ray."""
    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS") or None
    options: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
    try:
        if address:
            ray.init(address=address, **options)
        else:
            ray.init(num_cpus=max(workers, os.cpu_count() or 1), include_dashboard=False, **options)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise UserError(f"cannot connect to the Ray cluster at {address or 'a new local instance'}: "
                        f"{str(exc).splitlines()[0]}") from None
    return True


def play_on_ray(recipe: Any, scenes: list[Scene], workers: int, address: str | None,
                threads: int) -> Iterator[EpisodeResult]:
    """Yield each scene's EpisodeResult as it finishes (in completion order)."""
    ray = _ray()
    started = _connect(ray, address, workers)
    actors: list[Any] = []
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        if workers > cpus:
            raise UserError(f"--workers {workers} but the Ray cluster has {cpus:g} CPUs")
        remote = ray.remote(num_cpus=1, max_restarts=MAX_RETRIES, max_task_retries=MAX_RETRIES)(EpisodeActor)
        actors = [remote.remote(recipe, threads) for _ in range(min(workers, len(scenes)))]
        yield from _dispatch(ray, actors, deque(scenes))
    finally:
        for actor in actors:
            ray.kill(actor)
        if started:
            ray.shutdown()


def _dispatch(ray: Any, actors: list[Any], queue: deque[Scene]) -> Iterator[EpisodeResult]:
    pending: dict[Any, tuple[Any, Scene]] = {}

    def submit(actor: Any) -> None:
        if queue:
            scene = queue.popleft()
            pending[actor.play.remote(scene)] = (actor, scene)

    for actor in actors:
        submit(actor)
    while pending:
        (ref,), _ = ray.wait(list(pending), num_returns=1)
        actor, scene = pending.pop(ref)
        try:
            yield ray.get(ref)
        except (ray.exceptions.RayActorError, ray.exceptions.RayTaskError) as exc:
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            yield EpisodeResult(scene.index, scene.seed, "failed",
                                error=f"Ray worker lost after {MAX_RETRIES} retries: {reason}")
        submit(actor)
