"""Push-T for people: gym-pusht's own rendering with what the policy never sees drawn on top.

The obstacle regions (red), the path the disc has taken (grey) and the path the current plan predicts
(blue, from the rollout model), at the table's 512 px scale, then resized.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw

from inspo_bench.core.constraints import Circle, KeepOut, Rect
from inspo_bench.tasks.pusht.sim import PushTSim

TABLE_PX = 512.0
REGION_FILL = (230, 60, 60, 110)
PATH_COLOUR = (110, 110, 110, 255)
PLAN_COLOUR = (40, 90, 230, 255)


def debug_frame(sim: PushTSim, regions: Sequence[KeepOut], size: int, planned: np.ndarray | None,
                executed: np.ndarray) -> np.ndarray:
    """(size, size, 3) uint8: the table with regions, executed path (M, S, 2) and planned path (T, S, 2)."""
    base = Image.fromarray(sim.env._render(visualize=True)).convert("RGBA")
    scale = base.width / TABLE_PX
    overlay = Image.new("RGBA", base.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    for keep_out in regions:
        _draw_region(draw, keep_out, scale)
    for points, colour in ((executed, PATH_COLOUR), (planned, PLAN_COLOUR)):
        if points is not None and len(points):
            xy = [(float(x) * scale, float(y) * scale) for x, y in np.asarray(points).reshape(-1, 2)]
            draw.line(xy, fill=colour, width=max(2, int(5 * scale)))
    frame = Image.alpha_composite(base, overlay).convert("RGB")
    return np.asarray(frame.resize((size, size), Image.Resampling.LANCZOS))


def _draw_region(draw: ImageDraw.ImageDraw, keep_out: KeepOut, scale: float) -> None:
    region = keep_out.region
    cx, cy = (float(v) * scale for v in region.center)
    if isinstance(region, Circle):
        r = region.radius * scale
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=REGION_FILL, outline=(200, 30, 30, 255), width=2)
    elif isinstance(region, Rect):
        hx, hy = (float(v) * scale for v in region.half)
        draw.rectangle((cx - hx, cy - hy, cx + hx, cy + hy), fill=REGION_FILL, outline=(200, 30, 30, 255), width=2)
