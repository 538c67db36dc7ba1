"""The one protocol every generative policy implements."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch


@runtime_checkable
class GenerativePolicy(Protocol):
    """Noise of `noise_shape` in, an action chunk (T_a, action_dim) in world units out.

    `nfe` is the number of sequential network evaluations per chunk (1 for a one-step policy).
    `digest` identifies the weights (a checkpoint's sha256), so runs of different weights never mix.
    """

    name: str
    noise_shape: tuple[int, ...]
    nfe: int
    digest: str

    def sample(self, obs: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """obs (B, T_o, *obs_shape), noise (B, *noise_shape) -> actions (B, T_a, action_dim)."""
        ...
