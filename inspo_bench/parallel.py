"""Process pools done one way: spawn (no forked torch threads or GL contexts), results streamed back."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any


def imap_unordered(fn: Callable[[Any], Any], items: Iterable[Any], workers: int,
                   initializer: Callable[..., None] | None = None, initargs: tuple[Any, ...] = ()) -> Iterator[Any]:
    """Yield fn(item) as each finishes; serial (in-process) when workers == 1. Ctrl-C cancels the rest."""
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
    finally:
        for future in futures:
            future.cancel()
        pool.shutdown(wait=True, cancel_futures=True)
