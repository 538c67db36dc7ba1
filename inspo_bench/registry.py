"""Name -> implementation tables: task packages, steerers, policies and policy kinds.

Entries are import paths, imported on first use, so the CLI starts fast and a missing optional
dependency only matters to the one who asks for it. Every table also takes `module:attr` for a name it
does not hold, so researchers plug in their own task, steerer or policy without editing this package.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from inspo_bench.errors import UserError

TASK_PACKAGES = {"pusht": "inspo_bench.tasks.pusht:PACKAGE", "can": "inspo_bench.tasks.can:PACKAGE",
                 "lift": "inspo_bench.tasks.lift:PACKAGE", "libero_spatial": "inspo_bench.tasks.libero_spatial:PACKAGE"}
STEERERS = {
    "none": "inspo_bench.steer.none:NoSteerer",
    "best_of_n": "inspo_bench.steer.best_of_n:BestOfNSteerer",
    "projection": "inspo_bench.steer.projection:ProjectionSteerer",
    "guided": "inspo_bench.steer.guided:GuidedSteerer",
    "inspo": "inspo_bench.steer.inspo:InspoSteerer",
}
STEERER_ALIASES = {"best-of-n": "best_of_n", "bon": "best_of_n"}
POLICIES = {"drifting": "inspo_bench.policies.shipped:drifting", "diffusion": "inspo_bench.policies.shipped:diffusion",
            "flow": "inspo_bench.policies.shipped:flow"}
POLICY_KINDS = {"drifting": "inspo_bench.policies.drifting:DriftingPolicy",
                "diffusion": "inspo_bench.policies.diffusion:DiffusionPolicy",
                "flow": "inspo_bench.policies.flow:FlowPolicy"}


def load_object(path: str) -> Any:
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)


def _lookup(table: dict[str, str], kind: str, name: str) -> Any:
    """A registered name, or `module:attr` for one that is not registered."""
    if name in table:
        return load_object(table[name])
    if ":" in name:
        try:
            return load_object(name)
        except (ImportError, AttributeError) as exc:
            raise UserError(f"cannot import {kind} '{name}': {exc}") from None
    raise UserError(f"unknown {kind} '{name}' (known: {', '.join(sorted(table)) or 'none yet'}; "
                    f"or module:attr)")


def task_package(name: str) -> Any:
    """A task's package: registered, or `module:attr` naming a TaskPackage or a Task class."""
    from inspo_bench.tasks.base import TaskPackage

    found = _lookup(TASK_PACKAGES, "task", name)
    if isinstance(found, TaskPackage):
        return found
    if isinstance(found, type):  # a bare Task class: frozen scenes only, no expert
        return TaskPackage(name=name, task=name, score_label=getattr(found, "score_label", "SR"))
    raise UserError(f"task '{name}' is neither a TaskPackage nor a Task class")


def steerer_class(name: str) -> Any:
    return _lookup(STEERERS, "steerer", STEERER_ALIASES.get(name, name))


def policy_factory(name: str) -> Callable[..., Any]:
    """A registered policy name, or `module:attr` naming a factory `f(suite) -> GenerativePolicy`."""
    return _lookup(POLICIES, "policy", name)


def policy_kind(name: str) -> Any:
    """A policy kind's class (it owns its config, loss, sampler and loader)."""
    return _lookup(POLICY_KINDS, "policy kind", name)
