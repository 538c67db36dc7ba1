"""Deployment-time constraints as differentiable functions: violation(points) > 0 means violated.

The same function scores planned rollouts (hinge penalties, with a safety margin) and decides whether
an executed true state violated the constraint (margin 0), so planner and judge never disagree on shape.
A task may also plan a limit that it never judges, where its rollout model stops holding (tasks/arm/reach.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import torch

from inspo_bench.core.errors import UserError


class Constraint(Protocol):
    """One deployment-time constraint on the features a task's rollout predicts, (..., S, F) per step."""

    def violation(self, features: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        """(...) > 0 where violated (by more than `margin` less), in the task's length unit."""
        ...


class Region(Protocol):
    def box(self) -> torch.Tensor:
        """(cx, cy, hx, hy, r) in float64: the region as a rounded box (`rounded_box_distance`), cast once to
        the points' dtype as the scene file's numbers would be (projection's QP linearizes in float64)."""
        ...

    def signed_distance(self, points: torch.Tensor) -> torch.Tensor:
        """Signed distance from points (..., 2) to the region's boundary, negative inside."""
        ...

    def to_dict(self) -> dict[str, Any]: ...


def rounded_box_distance(points: torch.Tensor, box: torch.Tensor) -> torch.Tensor:
    """Signed distance from points (..., 2) to a box rounded by a radius, box = (cx, cy, hx, hy, r): with
    zero half extents a circle, with zero radius an axis-aligned rectangle (the same numbers as each's own
    formula). One formula for both kinds, on a tensor, so a compiled planner sees every scene's regions as
    inputs of one graph rather than constants of a graph per scene."""
    box = box.to(points)
    q = (points - box[:2]).abs() - box[2:4]
    return torch.linalg.vector_norm(q.clamp(min=0.0), dim=-1) + q.max(-1).values.clamp(max=0.0) - box[4]


@dataclass(frozen=True)
class Circle:
    center: tuple[float, float]
    radius: float

    def box(self) -> torch.Tensor:
        return torch.tensor([*self.center, 0.0, 0.0, self.radius], dtype=torch.float64)

    def signed_distance(self, points: torch.Tensor) -> torch.Tensor:
        return rounded_box_distance(points, self.box())

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "circle", "center": list(self.center), "radius": self.radius}


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle given by its centre and half extents."""

    center: tuple[float, float]
    half: tuple[float, float]

    def box(self) -> torch.Tensor:
        return torch.tensor([*self.center, *self.half, 0.0], dtype=torch.float64)

    def signed_distance(self, points: torch.Tensor) -> torch.Tensor:
        return rounded_box_distance(points, self.box())

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "rect", "center": list(self.center), "half": list(self.half)}


def region_from_dict(data: dict[str, Any]) -> Region:
    """Parse one region of a scene file; anything malformed is a UserError."""
    try:
        kind = data["kind"]
        center = (float(data["center"][0]), float(data["center"][1]))
        if kind == "circle":
            radius = float(data["radius"])
            if radius <= 0:
                raise ValueError("radius must be positive")
            return Circle(center, radius)
        if kind == "rect":
            half = (float(data["half"][0]), float(data["half"][1]))
            if min(half) <= 0:
                raise ValueError("half extents must be positive")
            return Rect(center, half)
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise UserError(f"bad region {data!r}: {exc}") from None
    raise UserError(f"bad region {data!r}: kind must be 'circle' or 'rect'")


@dataclass(frozen=True)
class KeepOut:
    """A disc of radius `clearance` (the robot's body) must not overlap `region`."""

    region: Region
    clearance: float
    box: torch.Tensor = field(init=False, repr=False, compare=False)  # the region's geometry, made once

    def __post_init__(self) -> None:
        object.__setattr__(self, "box", self.region.box())

    def violation(self, points: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        """> 0 where the disc centred at each point overlaps the region (inflated by margin)."""
        return self.clearance + margin - rounded_box_distance(points, self.box)


def total_violation(constraints: Sequence[Constraint], points: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
    """Largest violation over all constraints, per point; <= 0 everywhere means feasible."""
    if not constraints:
        return torch.full(points.shape[:-1], -torch.inf, dtype=points.dtype, device=points.device)
    return torch.stack([c.violation(points, margin) for c in constraints]).max(0).values
