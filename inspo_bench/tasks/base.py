"""The one protocol every task implements, and what one executed action reports back to the runner."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch

from inspo_bench.spec import Scene


@dataclass(frozen=True)
class StepOutcome:
    task_score: float  # this step's score, 0-100
    success: bool
    violated: bool  # a constraint was broken by the true state during this step
    overlap: bool  # same test, made even when constraints are off (nominal runs)


class Task(Protocol):
    """A real simulator seen through the runner's loop: reset to a scene, observe, predict, step.

    `predictor()` freezes the current state and returns a differentiable map from action chunks
    (B, T, action_dim) to the features the `constraints` judge; `constraints` is empty in nominal runs.
    """

    name: str
    action_low: float
    action_high: float

    def reset(self, scene: Scene, constraints_on: bool = True) -> None: ...

    def observation(self) -> np.ndarray: ...

    @property
    def constraints(self) -> Sequence[Any]: ...

    def predictor(self) -> Callable[[torch.Tensor], torch.Tensor]: ...

    def step(self, action: np.ndarray) -> StepOutcome: ...
