from __future__ import annotations

import pytest
import torch

from inspo_bench.core.constraints import Circle, KeepOut, Rect, region_from_dict, total_violation
from inspo_bench.core.errors import UserError


def test_circle_and_rect_signed_distances() -> None:
    points = torch.tensor([[0.0, 0.0], [13.0, 0.0], [10.0, 0.0], [0.0, 20.0]])
    circle = Circle((0.0, 0.0), 10.0)
    assert torch.allclose(circle.signed_distance(points), torch.tensor([-10.0, 3.0, 0.0, 10.0]))
    rect = Rect((0.0, 0.0), (10.0, 5.0))
    # inside (depth 5 to the nearest side), outside along x, on the side, outside along y
    assert torch.allclose(rect.signed_distance(points), torch.tensor([-5.0, 3.0, 0.0, 15.0]))
    corner = rect.signed_distance(torch.tensor([[13.0, 9.0]]))
    assert torch.allclose(corner, torch.tensor([5.0]))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])  # planners in float32, projection's QP in 64
def test_one_rounded_box_formula_is_each_kinds_own_distance_and_gradient(dtype: torch.dtype) -> None:
    """Circles and rectangles share one formula (so a compiled planner sees one graph): to the last bit it is
    |p - c| - r for a circle and the box distance for a rectangle, values and gradients, in either dtype."""
    points = torch.rand(64, 2, generator=torch.Generator().manual_seed(0), dtype=dtype) * 200.0 - 100.0
    points.requires_grad_(True)
    circle, rect = Circle((3.5, -7.2501), 31.03), Rect((-12.0, 20.5), (17.72, 33.1))
    own_circle = torch.linalg.vector_norm(points - torch.tensor(circle.center, dtype=dtype), dim=-1) - circle.radius
    q = (points - torch.tensor(rect.center, dtype=dtype)).abs() - torch.tensor(rect.half, dtype=dtype)
    own_rect = torch.linalg.vector_norm(q.clamp(min=0.0), dim=-1) + q.max(-1).values.clamp(max=0.0)
    for region, own in ((circle, own_circle), (rect, own_rect)):
        shared = region.signed_distance(points)
        assert torch.equal(shared, own)
        assert torch.equal(*(torch.autograd.grad(d.sum(), points, retain_graph=True)[0] for d in (shared, own)))
    assert KeepOut(circle, 15.0) == KeepOut(Circle((3.5, -7.2501), 31.03), 15.0)  # the cached box takes no part


def test_keep_out_violation_sign_margin_and_gradients() -> None:
    keep = KeepOut(Circle((0.0, 0.0), 10.0), clearance=15.0)
    points = torch.tensor([[24.0, 0.0], [26.0, 0.0], [0.0, 0.0]], requires_grad=True)
    v = keep.violation(points)
    assert v[0] > 0 and v[1] < 0 and v[2] > 0
    assert keep.violation(points, margin=2.0)[1] > 0
    v.sum().backward()
    assert torch.isfinite(points.grad).all()
    rect = KeepOut(Rect((100.0, 0.0), (5.0, 5.0)), 15.0)
    inside_rect = torch.cat([points.detach(), torch.tensor([[100.0, 0.0]])])
    both = total_violation([keep, rect], inside_rect)
    # The largest violation per point: the circle's for the first three, the rectangle's (15 + 5) for the last.
    assert torch.allclose(both, torch.tensor([1.0, -1.0, 25.0, 20.0]))


@pytest.mark.parametrize("bad", [{"kind": "hexagon", "center": [0, 0]}, {"kind": "circle", "center": [0, 0]},
                                 {"kind": "circle", "center": [0, 0], "radius": -1},
                                 {"kind": "rect", "center": [0], "half": [1, 1]}])
def test_malformed_regions_are_user_errors(bad: dict) -> None:
    with pytest.raises(UserError):
        region_from_dict(bad)


def test_region_round_trip() -> None:
    for region in (Circle((1.0, 2.0), 3.0), Rect((4.0, 5.0), (6.0, 7.0))):
        assert region_from_dict(region.to_dict()) == region
