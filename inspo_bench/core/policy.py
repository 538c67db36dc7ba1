"""The protocols every generative policy implements, and the spec a policy (and its checkpoint) declares."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature, ObsHistory, describe


@dataclass(frozen=True)
class PolicySpec:
    """What a policy was trained for: its observation features, horizons and action size.

    A checkpoint records it, and a run refuses a policy whose spec differs from the suite's."""

    features: tuple[Feature, ...]
    observe: int
    predict: int
    action_dim: int

    def to_dict(self) -> dict[str, Any]:
        return {"features": [f.to_dict() for f in self.features], "observe": self.observe,
                "predict": self.predict, "action_dim": self.action_dim}

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> PolicySpec:
        return PolicySpec(tuple(Feature.from_dict(f) for f in data["features"]), int(data["observe"]),
                          int(data["predict"]), int(data["action_dim"]))

    def mismatch(self, features: Sequence[Feature], observe: int, predict: int, action_dim: int) -> str | None:
        """What differs from a suite's task and horizons, in words; None when they fit."""
        if tuple(features) != self.features:
            return f"observation features {describe(self.features)} (the suite's task has {describe(features)})"
        for what, mine, theirs in (("observe", self.observe, observe), ("predict", self.predict, predict),
                                   ("action size", self.action_dim, action_dim)):
            if mine != theirs:
                return f"{what} {mine} (the suite has {theirs})"
        return None


@runtime_checkable
class GenerativePolicy(Protocol):
    """Noise of `noise_shape` in, an action chunk in world units out, conditioned on an encoded observation.

    A steerer encodes the observation history once per planning call (`encode`) and shares the result
    across all its particles, samples and iterations (`sample`); gradients flow through `sample` only.
    `nfe` is the number of sequential network evaluations per chunk (1 for a one-step policy).
    `digest` identifies the weights (a checkpoint's sha256), so runs of different weights never mix.
    """

    name: str
    noise_shape: tuple[int, ...]
    nfe: int
    digest: str
    spec: PolicySpec

    def encode(self, obs: ObsHistory) -> torch.Tensor:
        """Observation history (batch, T_o, *shape) per feature -> condition (batch, C)."""
        ...

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """cond (1 or B, C), noise (B, *noise_shape) -> actions (B, T, action_dim) from the current step on."""
        ...


class Guide(Protocol):
    """What guided steering hands a GuidablePolicy: a strength and the cost gradient at each step."""

    strength: float

    def gradient(self, x: torch.Tensor, clean: torch.Tensor) -> torch.Tensor | None:
        """d cost(clean) / d x for the current sample x (requires grad) and its predicted clean chunk in
        world units (a differentiable function of x); None when there is nothing to push away from."""
        ...


@runtime_checkable
class GuidablePolicy(GenerativePolicy, Protocol):
    """A multi-step sampler whose every denoising / integration step can be guided.

    At each step the policy predicts the clean chunk from the current sample, asks `guide.gradient`, and
    moves its own prediction (noise for DDPM/DDIM, velocity for flow matching) against that gradient,
    scaled by `guide.strength` and its own noise level."""

    def sample_guided(self, cond: torch.Tensor, noise: torch.Tensor, guide: Guide) -> torch.Tensor: ...


def check_compatible(policy: GenerativePolicy, features: Sequence[Feature], observe: int, predict: int,
                     action_dim: int, suite: str) -> None:
    """A one-line error naming the first mismatch between a policy's spec and a suite."""
    problem = policy.spec.mismatch(features, observe, predict, action_dim)
    if problem is not None:
        raise UserError(f"policy '{policy.name}' ({policy.digest[:12]}) does not fit suite '{suite}': it has {problem}")
