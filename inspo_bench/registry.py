"""Name -> implementation tables for tasks, scene generators, steerers and policies.

Entries are import paths, imported on first use, so the CLI starts fast and a missing optional
dependency only matters to the one who asks for it. A policy may also be named as `module:attr`
(a callable taking the suite), so researchers can plug in their own without editing this file.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from inspo_bench.errors import UserError

TASKS = {"pusht": "inspo_bench.tasks.pusht.task:PushTTask", "can": "inspo_bench.tasks.can.task:CanTask"}
SCENE_GENERATORS = {"pusht": "inspo_bench.tasks.pusht.scenes:generate_scene",
                    "can": "inspo_bench.tasks.can.scenes:generate_scene"}
RANDOM_STARTS = {"pusht": "inspo_bench.tasks.pusht.scenes:random_start",
                 "can": "inspo_bench.tasks.can.scenes:random_start"}  # obstacle-free starts (held-out evaluation)
STEERERS = {
    "none": "inspo_bench.steer.none:NoSteerer",
    "best_of_n": "inspo_bench.steer.best_of_n:BestOfNSteerer",
    "projection": "inspo_bench.steer.projection:ProjectionSteerer",
    "guided": "inspo_bench.steer.guided:GuidedSteerer",
    "inspo": "inspo_bench.steer.inspo:InspoSteerer",
}
STEERER_ALIASES = {"best-of-n": "best_of_n", "bon": "best_of_n"}
POLICIES = {"drifting": "inspo_bench.policies.shipped:drifting", "diffusion": "inspo_bench.policies.shipped:diffusion"}


def load_object(path: str) -> Any:
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)


def _lookup(table: dict[str, str], kind: str, name: str) -> Any:
    if name not in table:
        raise UserError(f"unknown {kind} '{name}' (known: {', '.join(sorted(table)) or 'none yet'})")
    return load_object(table[name])


def task_class(name: str) -> Any:
    return _lookup(TASKS, "task", name)


def scene_generator(task: str) -> Callable[[int, int], Any]:
    return _lookup(SCENE_GENERATORS, "task", task)


def random_start(task: str) -> Callable[[Any], tuple[float, ...]]:
    return _lookup(RANDOM_STARTS, "task for held-out evaluation", task)


def steerer_class(name: str) -> Any:
    return _lookup(STEERERS, "steerer", STEERER_ALIASES.get(name, name))


def policy_factory(name: str) -> Callable[..., Any]:
    """A registered policy name, or `module:attr` naming a factory `f(suite) -> GenerativePolicy`."""
    if ":" in name and name not in POLICIES:
        try:
            return load_object(name)
        except (ImportError, AttributeError) as exc:
            raise UserError(f"cannot import policy '{name}': {exc}") from None
    return _lookup(POLICIES, "policy", name)
