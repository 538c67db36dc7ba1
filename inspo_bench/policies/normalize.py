"""Per-dimension min/max normalization to [-1, 1], stored in the checkpoint with the weights."""

from __future__ import annotations

import copy

import torch


class MinMax:
    def __init__(self, low: torch.Tensor, high: torch.Tensor) -> None:
        self.low = low.float()
        # A constant dimension maps to 0 instead of dividing by zero.
        self.span = torch.where(high - low > 1e-6, high - low, torch.ones_like(high)).float()

    @staticmethod
    def fit(data: torch.Tensor) -> MinMax:
        flat = data.reshape(-1, data.shape[-1]).float()
        return MinMax(flat.min(0).values, flat.max(0).values)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.low) / self.span * 2.0 - 1.0

    def unnormalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x + 1.0) / 2.0 * self.span + self.low

    def to(self, device: torch.device) -> MinMax:
        """The same normalizer on `device` (its span moved as it is, not recomputed from low + span)."""
        moved = copy.copy(self)
        moved.low, moved.span = self.low.to(device), self.span.to(device)
        return moved

    def state(self) -> dict[str, torch.Tensor]:
        return {"low": self.low, "high": self.low + self.span}

    @staticmethod
    def from_state(state: dict[str, torch.Tensor]) -> MinMax:
        return MinMax(state["low"], state["high"])
