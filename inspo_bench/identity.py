"""Run identity across versions: how a run made before steerer versions is found again.

A run's config names its steerer's `steerer_version` and *every* parameter. Runs made before that left
the version out and omitted parameters added later whenever they stood at their defaults; such a run is
version 1 of its steerer with those defaults, so `legacy_upgrade` rewrites its stored config in today's
form, and the database adopts it when the rewritten config hashes to the run being asked for.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import MISSING, fields
from typing import TYPE_CHECKING, Any

from inspo_bench import registry

if TYPE_CHECKING:
    from inspo_bench.worker import Worker

Upgrade = Callable[[dict[str, Any]], dict[str, Any] | None]


def legacy_upgrade(worker: Worker) -> Upgrade:
    """For this worker's steerer: an old stored config -> today's form (None: not a legacy config)."""
    config_cls = getattr(type(worker.steerer), "Config", None)
    defaults = {} if config_cls is None else {f.name: f.default for f in fields(config_cls) if f.default is not MISSING}
    version = getattr(worker.steerer, "version", 1)

    def upgrade(old: dict[str, Any]) -> dict[str, Any] | None:
        if "steerer_version" in old or version != 1:
            return None
        name = old.get("steerer", "")
        return {**old, "steerer": registry.STEERER_ALIASES.get(name, name), "steerer_version": 1,
                "params": {**defaults, **old.get("params", {})}}

    return upgrade
