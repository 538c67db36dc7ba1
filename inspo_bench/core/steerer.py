"""The steerer protocol and what a planning call gets and returns."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from inspo_bench.core.constraints import Constraint
from inspo_bench.core.device import CPU_DEVICE
from inspo_bench.core.features import ObsHistory
from inspo_bench.core.policy import GenerativePolicy


@dataclass
class PlanContext:
    """Everything one planning call may use; task-specific state hides inside `predict`."""

    policy: GenerativePolicy
    obs: ObsHistory  # per feature, (1, T_o, *shape): the observation history, oldest first
    predict: Callable[[torch.Tensor], torch.Tensor]  # chunks (B, T, A) -> constrained features (B, T, S, F)
    constraints: Sequence[Constraint]
    margin: float  # planning safety margin added to every constraint
    execute: int  # T_e, the actions that will actually run
    generator: torch.Generator  # the episode's noise stream (seeded from the scene)
    bounds: tuple[float, float] = (-np.inf, np.inf)  # box limits of every action coordinate
    violation_unit: float = 1.0  # the suite's unit of violation (cost weights are per unit)
    hold: np.ndarray | None = None  # the task's holding chunk (T_a, A) from this state: brake and stay
    waypoints: Callable[[torch.Tensor], torch.Tensor] | None = None  # chunks -> features if commands were exact
    evasive: np.ndarray | None = None  # the task's evasive chunks (K, T_a, A) from this state (tasks.base.Evading)
    hold_after: Callable[[torch.Tensor, int], torch.Tensor] | None = None  # chunks -> holding tail (HoldsAfter)
    device: torch.device = CPU_DEVICE  # where the policy computes (device.py)

    def noise(self, n: int) -> torch.Tensor:
        """n draws of the policy's noise from the episode's stream, on the planning device (drawn on the
        CPU, so every device sees the same noise)."""
        return torch.randn((n, *self.policy.noise_shape), generator=self.generator).to(self.device)

    @cached_property
    def cond(self) -> torch.Tensor:
        """The policy's encoding of the observation, (1, C): computed once per planning call, shared by
        every particle, sample and iteration (no gradient flows into it)."""
        with torch.no_grad():
            return self.policy.encode({name: history.to(self.device) if isinstance(history, torch.Tensor)
                                       else history for name, history in self.obs.items()})


@dataclass
class Plan:
    actions: np.ndarray  # (T_a, action_dim) in world units
    info: dict[str, Any] = field(default_factory=dict)


class Steerer(Protocol):
    """Plans action chunks; `params()` (JSON-serializable, every parameter) and `version` identify its runs."""

    name: str
    default_policy: str
    version: int

    def params(self) -> dict[str, Any]: ...

    def reset(self) -> None:
        """Forget per-episode state (e.g. a warm-start population)."""
        ...

    def plan(self, ctx: PlanContext) -> Plan: ...


@runtime_checkable
class Accelerable(Protocol):
    """A steerer with compiled code of its own for --fast (INSPO's iteration graphs)."""

    def accelerate(self) -> None: ...


# What the harness reads from a steerer class beyond the protocol, with the value a plug-in that declares
# none of it gets (the shipped steerers declare them all in steer/config.py's ConfiguredSteerer).
TRAIT_DEFAULTS: dict[str, Any] = {
    "label": None, "order": 9, "version": 1, "fast_version": 1, "introduced": {}, "population": None,
    "alternative_policies": (), "default_policy": "drifting", "Config": None,
}


@dataclass(frozen=True)
class SteererTraits:
    """A steerer's table label and order, identity versions, the parameters it added since runs were first
    stored, what counts its population, its policies and its config class (None for a plug-in without one)."""

    label: str
    order: int
    version: int
    fast_version: int
    introduced: dict[str, Any]
    population: str | None
    alternative_policies: tuple[str, ...]
    default_policy: str
    config: Any


def traits(steerer: Any, name: str = "") -> SteererTraits:
    """The traits of a steerer class or instance, read in this one place (`name` labels a plug-in without one)."""
    found = {key: getattr(steerer, key, default) for key, default in TRAIT_DEFAULTS.items()}
    return SteererTraits(label=found["label"] or name, order=found["order"], version=found["version"],
                         fast_version=found["fast_version"], introduced=dict(found["introduced"]),
                         population=found["population"], alternative_policies=tuple(found["alternative_policies"]),
                         default_policy=found["default_policy"], config=found["Config"])
