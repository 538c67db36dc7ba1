"""Run identity across versions: how a run stored by an earlier version of the harness is found again.

A run's config names its steerer's `steerer_version` and *every* parameter. A stored config may lack
parameters added since (and, before versions existed, the version itself: that is version 1). Such a run
had, for each missing parameter, the value the steerer declares in `introduced` (the one that plans as
before the parameter existed), so `upgrade` rewrites its stored config in today's form, and the
database adopts the run when the rewritten config hashes to the run being asked for.

A task's `task_version` counts changes to how the same actions play out (controller, gripper, success test):
a run of an older version is another run, never resumed, and tables leave it out. Likewise a run of a
shipped suite whose file has changed since (another obstacle, horizon or step limit) is another run, and
tables leave it out: they show the suite as its file reads today.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from functools import cache
from typing import Any

from inspo_bench.core import registry, spec
from inspo_bench.core.errors import UserError
from inspo_bench.core.steerer import traits

Upgrade = Callable[[dict[str, Any]], dict[str, Any] | None]


def stored_upgrade(steerer: Any) -> Upgrade:
    """For this steerer: a stored config -> today's form (None: it cannot be this steerer's run)."""
    found = traits(steerer)
    version, introduced = found.version, found.introduced
    current = set(steerer.params())

    def upgrade(old: dict[str, Any]) -> dict[str, Any] | None:
        if old.get("steerer_version", 1) != version:
            return None
        params = {**{k: v for k, v in introduced.items() if k in current}, **old.get("params", {})}
        if set(params) != current:
            return None
        name = old.get("steerer", "")
        return {**old, "steerer": registry.STEERER_ALIASES.get(name, name), "steerer_version": version,
                "params": params}

    return upgrade


def task_version_entry(task: str) -> dict[str, int]:
    """What a run's config says of its task's version: nothing at version 1, so that runs from before
    versions existed keep their ids."""
    version = registry.task_package(task).task_version
    return {"task_version": version} if version > 1 else {}


def on_current_task(config: dict[str, Any]) -> bool:
    """Whether a stored run played its task as the task plays today (a task not installed here: kept)."""
    try:
        return config.get("task_version", 1) == registry.task_package(config["suite"]["task"]).task_version
    except (UserError, KeyError, TypeError):
        return True


def on_current_suite(config: dict[str, Any]) -> bool:
    """Whether a stored run played its suite as the suite file of that name here reads today (a suite not
    here, or a config without one: kept)."""
    stored = config.get("suite")
    if not isinstance(stored, dict) or not isinstance(stored.get("name"), str):
        return True
    today = _semantic_today(stored["name"])
    return today is None or today == stored


@cache
def _semantic_today(name: str) -> dict[str, Any] | None:
    """The suite file's semantic as a stored config holds it (JSON types), read once per process; None when
    there is no such suite here."""
    try:
        return json.loads(json.dumps(spec.load_suite(name).semantic(), default=str))
    except UserError:
        return None


def plays_as_today(config: dict[str, Any]) -> bool:
    """Whether a stored run's episodes are today's: its task's version and its suite's file unchanged."""
    return on_current_task(config) and on_current_suite(config)


FAST_SUFFIX = " --fast"  # a table or bench row of a method on the fast U-Net


def variant_label(config: dict[str, Any]) -> str:
    """What a run's configuration adds to its method's label: " --fast", " --device cuda", both or nothing."""
    return (FAST_SUFFIX if config.get("fast") else "") + (f" --device {config['device']}" if "device" in config else "")
