"""One HTML page: every suite's table, its plots, a strip and a video, and provenance.

Images are inlined (base64 PNG). Videos are files in the report's folder (played from there), or inlined too
(`report --inline`: one file that can be mailed or archived alone, megabytes larger per video).
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from PIL import Image

from inspo_bench.store import db

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1400px; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; } h3 { font-size: 1.05em; }
table { border-collapse: collapse; font-size: 0.82em; margin: 0.6em 0 1.2em; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: right; white-space: nowrap; }
th:first-child, td:first-child, td:nth-child(3) { text-align: left; }
th { background: #f2f2f2; }
img, video { max-width: 100%; border: 1px solid #ddd; margin: 0.3em 0; }
.scroll { overflow-x: auto; max-width: 100%; }
.note { color: #555; font-size: 0.9em; }
"""


@dataclass
class SuiteSection:
    title: str
    header: list[str]
    body: list[list[str]]
    plots: list[Path] = field(default_factory=list)
    strip: Image.Image | None = None
    strip_caption: str = ""
    videos: list[tuple[str, str]] = field(default_factory=list)  # (label, path relative to the page)
    paired: tuple[list[str], list[list[str]]] | None = None  # INSPO against each other method shown


def png_data(image: Image.Image | Path) -> str:
    """A data URL: a PNG file's own bytes, or the picture encoded as PNG."""
    if isinstance(image, Path):
        data = image.read_bytes()
    else:
        buffer = io.BytesIO()
        image.save(buffer, format="PNG", optimize=True)
        data = buffer.getvalue()
    return "data:image/png;base64," + base64.b64encode(data).decode()


def table_html(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    rows = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in body)
    # wide tables (the planner columns) scroll inside their own box instead of widening the page
    return f"<div class='scroll'><table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table></div>"


def provenance_rows(runs: Sequence[db.Run], label: dict[int, str]) -> tuple[list[str], list[list[str]]]:
    header = ["run", "suite", "method", "scene set", "git revision", "checkpoint sha256", "host", "versions",
              "finished"]
    body = [[str(r.id), r.suite, label.get(r.id, r.steerer),
             "frozen" if r.scene_seed is None else f"seed {r.scene_seed}", (r.git_rev or "?")[:12],
             (r.checkpoint_sha256 or "?")[:16], r.host or "?",
             ", ".join(f"{k} {v}" for k, v in sorted((r.versions or {}).items())),
             r.finished_at.strftime("%Y-%m-%d %H:%M") if r.finished_at else r.status] for r in runs]
    return header, body


def video_html(label: str, path: Path, folder: Path, inline: bool) -> str:
    """A playable video: its bytes inlined, or its file relative to the page's folder."""
    src = "data:video/mp4;base64," + base64.b64encode(path.read_bytes()).decode() if inline \
        else html.escape(str(path.relative_to(folder)))
    return f"<figure><video controls preload='metadata' src='{src}'></video><figcaption>{html.escape(label)}" \
           "</figcaption></figure>"


def page(title: str, sections: Sequence[SuiteSection], provenance: tuple[list[str], list[list[str]]],
         source: str, folder: Path, inline: bool = False) -> str:
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{STYLE}</style></head><body><h1>{html.escape(title)}</h1>",
             f"<p class='note'>From {html.escape(source)}, made {datetime.now(UTC):%Y-%m-%d %H:%M} UTC. "
             "Score: the task score, 0 for an episode with any violation; CR: episodes with a violation; "
             "Time: planning seconds per control step.</p>"]
    for s in sections:
        parts.append(f"<h2>{html.escape(s.title)}</h2>")
        parts.append(table_html(s.header, s.body))
        for plot in s.plots:
            parts.append(f"<img alt='{html.escape(plot.stem)}' src='{png_data(plot)}'>")
        if s.strip is not None:
            parts.append(f"<h3>{html.escape(s.strip_caption)}</h3>"
                         f"<img alt='trajectory strip' src='{png_data(s.strip)}'>")
        if s.paired is not None:
            parts.append("<h3>Paired on the shared scenes: INSPO against each method</h3>")
            parts.append(table_html(*s.paired))
        parts += [video_html(label, folder / path, folder, inline) for label, path in s.videos]
    parts.append("<h2>Provenance</h2>")
    parts.append(table_html(*provenance))
    parts.append("</body></html>")
    return "\n".join(parts)
