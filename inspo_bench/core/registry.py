"""Name -> implementation tables: task packages, steerers, policies and policy kinds.

Entries are import paths, imported on first use, so the CLI starts fast and a missing optional
dependency only matters to the one who asks for it. Every table also takes `module:attr` for a name it
does not hold, so researchers plug in their own task, steerer or policy without editing this package.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from inspo_bench.core.errors import UserError
from inspo_bench.core.plugins import load_object
from inspo_bench.core.steerer import traits

TASK_PACKAGES = {"pusht": "inspo_bench.tasks.pusht:PACKAGE", "can": "inspo_bench.tasks.can:PACKAGE",
                 "lift": "inspo_bench.tasks.lift:PACKAGE", "libero_spatial": "inspo_bench.tasks.libero_spatial:PACKAGE"}
STEERERS = {
    "none": "inspo_bench.steer.none:NoSteerer",
    "best_of_n": "inspo_bench.steer.best_of_n:BestOfNSteerer",
    "projection": "inspo_bench.steer.projection:ProjectionSteerer",
    "guided": "inspo_bench.steer.guided:GuidedSteerer",
    "inspo": "inspo_bench.steer.inspo:InspoSteerer",
    "cem": "inspo_bench.steer.cem:CemSteerer",
}
STEERER_ALIASES = {"best-of-n": "best_of_n", "bon": "best_of_n"}
POLICIES = {"drifting": "inspo_bench.policies.shipped:drifting", "diffusion": "inspo_bench.policies.shipped:diffusion",
            "flow": "inspo_bench.policies.shipped:flow"}
POLICY_KINDS = {"drifting": "inspo_bench.policies.drifting:DriftingPolicy",
                "diffusion": "inspo_bench.policies.diffusion:DiffusionPolicy",
                "flow": "inspo_bench.policies.flow:FlowPolicy"}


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
    from inspo_bench.core.task import TaskPackage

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


def default_policy(steerer: Any, suite: Any) -> str:
    """The policy a steerer runs when no --policy is given: its default, or the first of its alternatives that
    the suite ships where it ships no default (guided steers a flow policy on a suite without diffusion)."""
    found = traits(steerer)
    names = (found.default_policy, *found.alternative_policies)
    return next((name for name in names if name in suite.policies), found.default_policy)


def make_steerer(name: str, suite: Any, params: dict[str, Any]) -> Any:
    """The steerer with the suite's defaults for it, overridden by `params`."""
    steerer_cls = steerer_class(name)
    defaults = suite.steerer_defaults.get(getattr(steerer_cls, "name", name), {})
    try:
        return steerer_cls(**{**defaults, **params})
    except TypeError as exc:  # a steerer without a config (module:Class) rejecting a keyword
        raise UserError(f"steerer '{name}' does not take those parameters ({exc})") from None
