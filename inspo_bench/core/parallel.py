"""Process pools done one way: spawn (no forked torch threads or GL contexts), results streamed back."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from typing import Any

from inspo_bench.core.errors import UserError


def imap_unordered(fn: Callable[[Any], Any], items: Iterable[Any], workers: int,
                   initializer: Callable[..., None] | None = None, initargs: tuple[Any, ...] = ()) -> Iterator[Any]:
    """Yield fn(item) as each finishes; serial (in-process) when workers == 1. Ctrl-C or SIGTERM stops the rest."""
    items = list(items)
    if workers <= 1:
        if initializer is not None:
            initializer(*initargs)
        for item in items:
            yield fn(item)
        return
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                               initializer=initializer, initargs=initargs)
    futures: list[Future[Any]] = []
    try:
        futures = [pool.submit(fn, item) for item in items]
        for future in as_completed(futures):
            yield future.result()
    except BrokenProcessPool:
        raise UserError(f"a worker process died (killed, most often for memory: {workers} workers may need more "
                        f"than this machine has; try fewer)") from None
    except BaseException:  # interrupted, or the consumer stopped: the episodes in flight are never written
        _terminate_workers(pool)
        raise
    finally:
        for future in futures:
            future.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _terminate_workers(pool: ProcessPoolExecutor) -> None:
    """Stop the workers now rather than wait minutes for episodes whose rows would be thrown away."""
    for process in list((pool._processes or {}).values()):  # no public API before Python 3.14
        process.terminate()
