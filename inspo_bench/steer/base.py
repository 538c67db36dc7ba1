"""The steerer protocol and what a planning call gets and returns."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch

from inspo_bench.constraints import KeepOut
from inspo_bench.policies.base import GenerativePolicy


@dataclass
class PlanContext:
    """Everything one planning call may use; task-specific state hides inside `predict`."""

    policy: GenerativePolicy
    obs: torch.Tensor  # (T_o, *obs_shape) observation history, oldest first
    predict: Callable[[torch.Tensor], torch.Tensor]  # chunks (B, T, A) -> constrained points (B, T, S, 2)
    constraints: list[KeepOut]
    margin: float  # planning safety margin added to every constraint
    execute: int  # T_e, the actions that will actually run
    generator: torch.Generator  # the episode's noise stream (seeded from the scene)
    bounds: tuple[float, float] = (-np.inf, np.inf)  # box limits of every action coordinate
    violation_unit: float = 1.0  # the suite's unit of violation (cost weights are per unit)


@dataclass
class Plan:
    actions: np.ndarray  # (T_a, action_dim) in world units
    info: dict[str, Any] = field(default_factory=dict)


class Steerer(Protocol):
    name: str
    default_policy: str

    def params(self) -> dict[str, Any]:
        """JSON-serializable parameters: they enter the run's config hash."""
        ...

    def reset(self) -> None:
        """Forget per-episode state (e.g. a warm-start population)."""
        ...

    def plan(self, ctx: PlanContext) -> Plan: ...
