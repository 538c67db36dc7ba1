"""Commands that show what happened: figure (trajectory strips), video, plots and the HTML report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from inspo_bench.cli.app import DbOption, app, out, progress_bar
from inspo_bench.core.errors import UserError
from inspo_bench.core.home import results_dir

SuiteOption = Annotated[str | None, typer.Option("--suite", help="Suite name.")]
SceneSeedOption = Annotated[int | None, typer.Option("--scene-seed", help="Runs on generated scene set S "
                                                                          "(default: the frozen scenes).")]
ScenesOption = Annotated[int | None, typer.Option("--scenes", help="The scene set's first N scenes (the scene "
                                                                   "must be among them).")]
VIDEO_EVERY, VIDEO_SIZE, VIDEO_FPS = 2, 256, 10  # `video`'s defaults, and the report's videos
SizeOption = Annotated[int, typer.Option("--size", help="Frame size in pixels.", min=32, max=1024)]


def _check_scene(scene: int, n_scenes: int | None) -> None:
    if scene < 0:
        raise UserError(f"--scene must be >= 0, got {scene}")
    if n_scenes is not None and scene >= n_scenes:
        raise UserError(f"--scene {scene} is outside the scene set's first {n_scenes} scenes (0..{n_scenes - 1})")


def _check_suffix(path: Path, allowed: tuple[str, ...], flag: str) -> None:
    if path.suffix.lower() not in allowed:
        raise UserError(f"{flag} {path} must end in {' or '.join(allowed)}")


def _run_ids(raw: str | None) -> list[int] | None:
    if raw is None:
        return None
    try:
        ids = [int(x) for x in raw.split(",") if x.strip()]
    except ValueError:
        raise UserError(f"--runs must be run ids separated by commas, got {raw!r}") from None
    if not ids:
        raise UserError("--runs names no run")
    return ids


@app.command()
def figure(
    suite: SuiteOption = None,
    scene: Annotated[int, typer.Option("--scene", help="Scene index within the scene set.")] = 0,
    runs: Annotated[str | None, typer.Option("--runs", help="Run ids, comma-separated (default: one run per "
                                                             "method of the suite).")] = None,
    frames: Annotated[int, typer.Option("--frames", help="Evenly spaced frames per row (the first violating "
                                                         "one is added).", min=2, max=20)] = 6,
    size: SizeOption = 160,
    scene_seed: SceneSeedOption = None,
    n_scenes: ScenesOption = None,
    out_path: Annotated[Path | None, typer.Option("--out", help="PNG to write (default "
                                                                "$INSPO_HOME/figures/SUITE_sceneK.png).")] = None,
    db_url: DbOption = None,
) -> None:
    """A trajectory strip: one row per method on one scene, re-simulated from the database."""
    from inspo_bench.report import gallery
    from inspo_bench.store import db

    engine = db.open_existing(db_url)
    _check_scene(scene, n_scenes)
    ids = _run_ids(runs)
    if ids is None and suite is None:
        raise UserError("figure needs --suite (or --runs)")
    chosen = gallery.runs_by_id(engine, ids, suite) if ids else gallery.method_runs(engine, str(suite), scene_seed,
                                                                                     scene)
    gallery.same_scene_set(chosen)
    if ids and scene_seed is not None and chosen[0].scene_seed != scene_seed:
        raise UserError(f"run {chosen[0].id} is not on scene seed {scene_seed}")
    where = "" if chosen[0].scene_seed is None else f"_seed{chosen[0].scene_seed}"
    path = out_path or results_dir() / "figures" / f"{chosen[0].suite}{where}_scene{scene}.png"
    _check_suffix(path, (".png",), "--out")
    image = _strip(engine, chosen, scene, frames, size)
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path)
    out.print(f"wrote {path} ({len(chosen)} runs: {', '.join(str(r.id) for r in chosen)})", highlight=False)


def _strip(engine: Any, runs: list[Any], scene: int, frames: int, size: int) -> Any:
    from inspo_bench.report import gallery

    with progress_bar() as bar:
        task = bar.add_task(f"replaying scene {scene}", total=len(runs), info="")
        image = gallery.figure(engine, runs, scene, frames, size,
                               progress=lambda what: bar.update(task, advance=0, info=what))
        bar.update(task, completed=len(runs), info="done")
    return image


@app.command()
def video(
    run_id: Annotated[int, typer.Argument(help="Run id (see `table --format csv` or `show`).")],
    scene: Annotated[int, typer.Option("--scene", help="Scene index within the run's scene set.")] = 0,
    fmt: Annotated[str, typer.Option("--format", help="mp4 | gif")] = "mp4",
    every: Annotated[int, typer.Option("--every", help="A frame every N env steps.", min=1)] = VIDEO_EVERY,
    fps: Annotated[int, typer.Option("--fps", help="Frames per second.", min=1, max=60)] = VIDEO_FPS,
    size: SizeOption = VIDEO_SIZE,
    out_path: Annotated[Path | None, typer.Option("--out", help="File to write (default "
                                                                "$INSPO_HOME/videos/runN_sceneK.FORMAT).")] = None,
    db_url: DbOption = None,
) -> None:
    """One episode as a video with the plan overlay and a caption (method, step, violation)."""
    from inspo_bench.report import gallery
    from inspo_bench.store import db

    if fmt not in ("mp4", "gif"):
        raise UserError(f"--format must be mp4 or gif, got {fmt!r}")
    _check_scene(scene, None)
    engine = db.open_existing(db_url)
    (run,) = gallery.runs_by_id(engine, [run_id], None)
    path = out_path or results_dir() / "videos" / f"run{run_id}_scene{scene}.{fmt}"
    _check_suffix(path, (f".{fmt}",), "--out")
    with progress_bar() as bar:
        task = bar.add_task(f"run {run_id} scene {scene}", total=1, info="replaying")
        replayed = gallery.video(engine, run, scene, path, every, size, fps)
        bar.update(task, completed=1, info=f"{len(replayed.frames)} frames")
    out.print(f"wrote {path}", highlight=False)


@app.command()
def plots(
    suite: SuiteOption = None,
    scene_seed: SceneSeedOption = None,
    out_dir: Annotated[Path | None, typer.Option("--out", help="Folder for the PNGs (default "
                                                    "$INSPO_HOME/plots).")] = None,
    db_url: DbOption = None,
) -> None:
    """Score against planning time, CR against N_p, CR and score against w: per suite and scene set."""
    from inspo_bench.report.plots import suite_plots
    from inspo_bench.report.tables import score_label, summary_frame
    from inspo_bench.store import db

    frame = _rows(summary_frame(db.open_existing(db_url), suite), scene_seed)
    folder = out_dir or results_dir() / "plots"
    for (name, scene_set), group in frame.groupby(["suite", "scene_set"], sort=False):
        for path in suite_plots(group, f"{name}, {scene_set}", score_label(group["task"].iloc[0]), folder):
            out.print(f"wrote {path}", highlight=False)


def _rows(frame: Any, scene_seed: int | None) -> Any:
    from inspo_bench.report.tables import scene_set_label

    if frame.empty:
        raise UserError("no finished runs in the database for that selection")
    if scene_seed is not None:
        frame = frame[frame["scene_set"] == scene_set_label(scene_seed)]
        if frame.empty:
            raise UserError(f"no finished runs on scene seed {scene_seed}")
    return frame


def _pictures(engine: Any, section: Any, name: str, scene_set: str, seed: int | None, scene: int, frames: int,
              size: int, videos: bool, folder: Path) -> None:
    """A report section's strip, INSPO's paired comparisons and its video."""
    from inspo_bench.report import gallery

    runs = gallery.method_runs(engine, name, seed, scene)
    section.strip = _strip(engine, runs, scene, frames, size)
    section.strip_caption = f"Scene {scene}, one row per method"
    section.paired = gallery.paired_rows(engine, runs)
    inspo = [r for r in runs if r.steerer == "inspo"][:1]
    if videos and inspo:
        path = folder / "videos" / f"{name}_{scene_set.replace(' ', '')}_run{inspo[0].id}_scene{scene}.mp4"
        with progress_bar() as bar:
            task = bar.add_task(f"video run {inspo[0].id}", total=1, info="")
            gallery.video(engine, inspo[0], scene, path, VIDEO_EVERY, VIDEO_SIZE, VIDEO_FPS)
            bar.update(task, completed=1)
        section.videos.append((f"INSPO, run {inspo[0].id}, scene {scene}", str(path.relative_to(folder))))


@app.command()
def report(
    suite: Annotated[str | None, typer.Option("--suite", help="Suites, comma-separated (default: all).")] = None,
    scene: Annotated[int, typer.Option("--scene", help="The scene each suite's strip and video show.")] = 0,
    scene_seed: SceneSeedOption = None,
    frames: Annotated[int, typer.Option("--frames", help="Frames per strip row.", min=2, max=20)] = 6,
    size: SizeOption = 128,
    videos: Annotated[bool, typer.Option("--videos/--no-videos", help="One video per suite (INSPO's run).")] = True,
    inline: Annotated[bool, typer.Option("--inline/--no-inline", help="One HTML file with the videos embedded "
                                         "(--out names the file) instead of a folder.")] = False,
    out_path: Annotated[Path | None, typer.Option("--out", help="The report's folder (the page is "
                                                  "FOLDER/index.html; default $INSPO_HOME/report), or with "
                                                  "--inline the HTML file (default $INSPO_HOME/report.html).")]
    = None,
    db_url: DbOption = None,
) -> None:
    """An HTML report: tables, plots, one strip and one video per suite, provenance; a folder or one file."""
    import tempfile

    if inline:
        page_path = out_path or results_dir() / "report.html"
        with tempfile.TemporaryDirectory(prefix="inspo-report-") as media:
            _write_report(page_path, Path(media), db_url, suite, scene, scene_seed, frames, size, videos, True)
    else:
        folder = out_path or results_dir() / "report"
        if folder.suffix == ".html":
            raise UserError(f"--out {folder}: without --inline the report is a folder (its page FOLDER/index.html); "
                            "give a folder, or add --inline for one file")
        _write_report(folder / "index.html", folder, db_url, suite, scene, scene_seed, frames, size, videos, False)


def _write_report(page_path: Path, folder: Path, db_url: str | None, suite: str | None, scene: int,
                  scene_seed: int | None, frames: int, size: int, videos: bool, inline: bool) -> None:
    import pandas as pd

    from inspo_bench.report import gallery, html
    from inspo_bench.report.plots import suite_plots
    from inspo_bench.report.tables import display_rows, score_label, summary_frame
    from inspo_bench.store import db

    engine = db.open_existing(db_url)
    frame = _rows(summary_frame(engine), scene_seed)
    if suite:
        frame = frame[frame["suite"].isin([s.strip() for s in suite.split(",")])]
        if frame.empty:
            raise UserError(f"no finished runs of suite(s) {suite}")
    for place in {folder, page_path.parent}:  # one folder, unless --inline writes the page elsewhere
        _writable(place)
    sections = []
    for (name, scene_set), group in frame.groupby(["suite", "scene_set"], sort=False):
        label = score_label(group["task"].iloc[0])
        section = html.SuiteSection(f"{name} ({group['obs'].iloc[0]}, {scene_set})",
                                    *display_rows(group, label, ("planner",)))
        section.plots = suite_plots(group, f"{name}, {scene_set}", label, folder / "report_files")
        stored_seed = group["scene_seed"].iloc[0]
        seed = None if pd.isna(stored_seed) else int(stored_seed)
        try:  # a suite whose runs cannot be pictured still gets its table and plots
            _pictures(engine, section, name, scene_set, seed, scene, frames, size, videos, folder)
        except UserError as exc:
            out.print(f"{name}, {scene_set}: no strip or video ({exc})")
        sections.append(section)
    listed = gallery.runs_by_id(engine, sorted(frame["run_id"].astype(int)), None)
    provenance = html.provenance_rows(listed, {r.id: gallery.run_label(r, ", ") for r in listed})
    page_path.write_text(html.page("inspo-bench report", sections, provenance, db.safe_url(db.resolve_url(db_url)),
                                   folder, inline))
    out.print(f"wrote {page_path}")


def _writable(folder: Path) -> None:
    """The folder exists and takes files, or one line saying why not."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".inspo-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UserError(f"cannot write to {folder}: {exc.strerror or exc}") from None
