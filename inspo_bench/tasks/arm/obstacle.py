"""The deployment-time obstacle of the robosuite tasks: a sphere on a known path, and its keep-out constraint."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from inspo_bench.core.errors import UserError


@dataclass(frozen=True)
class ObstaclePath:
    """centre + amplitude * sin(2 pi t / period + phase), t in control steps (amplitude 0: a static sphere)."""

    radius: float
    center: tuple[float, float, float]
    amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    period: float = 1.0
    phase: float = 0.0

    def at(self, steps: np.ndarray | float) -> np.ndarray:
        s = np.sin(2 * np.pi * np.asarray(steps, dtype=np.float64) / self.period + self.phase)
        return np.asarray(self.center) + np.asarray(self.amplitude) * np.asarray(s)[..., None]

    @staticmethod
    def from_options(data: Any) -> ObstaclePath:
        try:
            path = ObstaclePath(float(data["radius"]), tuple(float(v) for v in data["center"]),
                                tuple(float(v) for v in data.get("amplitude", (0.0, 0.0, 0.0))),
                                float(data.get("period", 1.0)), float(data.get("phase", 0.0)))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise UserError(f"bad [options.obstacle] {data!r}: {exc!r}") from None
        if len(path.center) != 3 or len(path.amplitude) != 3 or path.radius <= 0 or path.period <= 0:
            raise UserError(f"bad [options.obstacle] {data!r}: 3-D centre/amplitude, positive radius and period")
        return path


@dataclass(frozen=True)
class SphereKeepOut:
    """Future sphere centres (T, 3) for the chunk's steps; violated when any of the first `points` xyz
    triples of a feature vector (the eef, the object, ...) comes within the radius."""

    centers: torch.Tensor
    radius: float
    points: int = 2

    def violation(self, features: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        centers = self.centers[: features.shape[-3]].to(features)[:, None, :]  # (T, 1, 3)
        nearest = torch.linalg.vector_norm(features[..., 0:3] - centers, dim=-1)
        for k in range(1, self.points):
            nearest = torch.minimum(nearest, torch.linalg.vector_norm(features[..., 3 * k:3 * k + 3] - centers, dim=-1))
        return self.radius + margin - nearest
