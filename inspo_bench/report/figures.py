"""Trajectory strips and episode videos from replayed episodes (the paper's Figs. 2-5).

A strip has one row per method on the same scene: frames at evenly spaced env steps plus the first
violating one, each framed red if a constraint was broken during that step, green once the task has
succeeded, grey otherwise; the row's label says the method, its parameters and the episode's outcome.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from inspo_bench.analysis.replay import Outcome, Replay, evenly_spaced

RED, GREEN, GREY, WHITE, INK = (220, 40, 40), (40, 170, 60), (200, 200, 200), (255, 255, 255), (20, 20, 20)
BORDER = 5
LABEL_WIDTH = 230
CAPTION_HEIGHT = 22


@dataclass
class StripRow:
    label: str
    replay: Replay


def strip_steps(outcome: Outcome, count: int) -> list[int]:
    """`count` evenly spaced env steps from 0 to the episode's end, plus its first violating step."""
    steps = set(evenly_spaced(outcome.steps, count))
    if outcome.first_violation is not None:
        steps.add(outcome.first_violation)
    return sorted(steps)


def border_colour(outcome: Outcome, step: int) -> tuple[int, int, int]:
    if step in outcome.violating_steps:
        return RED
    if outcome.success_step is not None and step >= outcome.success_step:
        return GREEN
    return GREY


def outcome_text(outcome: Outcome) -> str:
    result = f"score {0.0 if outcome.violated else outcome.task_score:.1f}"
    if outcome.violated:
        result += f", violated ({outcome.violation_steps} steps)"
    elif outcome.success_step is not None:
        result += ", success"
    return result


def strip(rows: Sequence[StripRow], count: int, title: str) -> Image.Image:
    """One image: a title line, then a row per method of framed frames with step captions."""
    font, small = _font(15), _font(12)
    per_row = [strip_steps(row.replay.outcome, count) for row in rows]
    size = next(iter(rows[0].replay.frames.values())).shape[0]
    cell = size + 2 * BORDER
    width = LABEL_WIDTH + cell * max(len(steps) for steps in per_row)
    width = max(width, int(ImageDraw.Draw(Image.new("RGB", (1, 1))).textlength(title, font=font)) + 16)
    height = 30 + len(rows) * (cell + CAPTION_HEIGHT)
    canvas = Image.new("RGB", (width, height), WHITE)
    draw = ImageDraw.Draw(canvas)
    draw.text((8, 6), title, fill=INK, font=font)
    for r, (row, steps) in enumerate(zip(rows, per_row, strict=True)):
        top = 30 + r * (cell + CAPTION_HEIGHT)
        draw.multiline_text((8, top + 8), f"{row.label}\n{outcome_text(row.replay.outcome)}", fill=INK, font=small,
                            spacing=4)
        for c, step in enumerate(steps):
            left = LABEL_WIDTH + c * cell
            draw.rectangle((left, top, left + cell - 1, top + cell - 1), fill=border_colour(row.replay.outcome, step))
            canvas.paste(Image.fromarray(row.replay.frames[step]), (left + BORDER, top + BORDER))
            draw.text((left + BORDER, top + cell + 3), f"t = {step}", fill=INK, font=small)
    return canvas


def captioned(frame: np.ndarray, caption: str, colour: tuple[int, int, int]) -> np.ndarray:
    """A video frame: the picture framed in `colour` over a caption line."""
    size = frame.shape[0]
    canvas = Image.new("RGB", (size + 2 * BORDER, size + 2 * BORDER + CAPTION_HEIGHT), colour)
    canvas.paste(Image.fromarray(frame), (BORDER, BORDER))
    draw = ImageDraw.Draw(canvas)
    draw.rectangle((0, size + 2 * BORDER, canvas.width, canvas.height), fill=WHITE)
    draw.text((BORDER, size + 2 * BORDER + 4), caption, fill=INK, font=_font(12))
    width, height = canvas.size  # even sizes for H.264
    return np.asarray(canvas.crop((0, 0, width - width % 2, height - height % 2)))


def write_video(frames: Sequence[np.ndarray], path: Path, fps: int) -> None:
    """MP4 (H.264 through imageio-ffmpeg's bundled ffmpeg) or GIF, by the file's suffix."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gif":
        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return
    import imageio.v2 as imageio

    with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=1) as writer:
        for frame in frames:
            writer.append_data(frame)


def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType
        return ImageFont.load_default()
