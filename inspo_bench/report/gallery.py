"""What `figure`, `video` and `report` show: which runs stand for the methods, and their replayed pictures."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from PIL import Image
from sqlalchemy import select
from sqlalchemy.orm import Session

from inspo_bench.analysis.replay import Replay, replay, replayable
from inspo_bench.core.errors import UserError
from inspo_bench.core.steerer import traits
from inspo_bench.report.figures import StripRow, border_colour, captioned, strip, write_video
from inspo_bench.report.tables import method_label, param_label, steerer_info, suite_defaults
from inspo_bench.store import db

Progress = Callable[[str], None]


def run_label(run: db.Run, sep: str = "\n") -> str:
    """Method (and NFE) with the run's parameters after `sep` (a strip row's two lines, or one)."""
    param = param_label(run.steerer, run.params)
    nfe = f", NFE {run.nfe}" if (run.nfe or 1) > 1 else ""
    return method_label(run.steerer, run.policy) + nfe + ("" if param == "--" else f"{sep}{param}")


def method_runs(engine: Any, suite: str, scene_seed: int | None, scene: int) -> list[db.Run]:
    """One run per method (steerer and policy) of the suite's scene set that played `scene` and can be
    replayed (today's steerer version): the newest at the suite's default parameters where there is one,
    else the newest; in the table's row order."""
    with Session(engine) as session:
        query = select(db.Run).where(db.Run.suite == suite, db.Run.nominal.is_(False))
        query = query.where(db.Run.scene_seed.is_(None) if scene_seed is None else db.Run.scene_seed == scene_seed)
        runs = list(session.scalars(query.order_by(db.Run.id)))
        played = {run_id for (run_id,) in session.execute(
            select(db.Episode.run_id).where(db.Episode.scene_index == scene, db.Episode.status == "done"))}
        session.expunge_all()
    defaults = {steerer: suite_defaults(steerer, suite) for steerer in {r.steerer for r in runs}}

    def at_defaults(run: db.Run) -> bool:
        return bool(defaults[run.steerer]) and all(run.params.get(k) == v for k, v in defaults[run.steerer].items())

    chosen: dict[tuple[str, str], db.Run] = {}
    for run in (r for r in runs if r.id in played and replayable(r)):  # oldest first: newer ones replace
        key = (run.steerer, run.policy)
        if key not in chosen or at_defaults(run) or not at_defaults(chosen[key]):
            chosen[key] = run
    if not chosen:
        where = "its frozen scenes" if scene_seed is None else f"scene seed {scene_seed}"
        raise UserError(f"no run of suite '{suite}' ({where}) has played scene {scene}")
    return sorted(chosen.values(), key=lambda r: (traits(steerer_info(r.steerer)).order, r.policy, r.id))


def runs_by_id(engine: Any, run_ids: Sequence[int], suite: str | None) -> list[db.Run]:
    with Session(engine) as session:
        runs = [session.get(db.Run, run_id) for run_id in run_ids]
        session.expunge_all()
    for run_id, run in zip(run_ids, runs, strict=True):
        if run is None:
            raise UserError(f"no run {run_id} in the database")
        if suite and run.suite != suite:
            raise UserError(f"run {run_id} is a run of suite '{run.suite}', not '{suite}'")
    return [r for r in runs if r is not None]


def same_scene_set(runs: Sequence[db.Run]) -> None:
    """A strip compares runs on one scene: they must share the suite and the scene set."""
    first = runs[0]
    for run in runs[1:]:
        if (run.suite, run.scene_seed) != (first.suite, first.scene_seed):
            raise UserError(f"runs {first.id} and {run.id} are on different suites or scene sets: one strip "
                            f"shows one scene")


def figure(engine: Any, runs: Sequence[db.Run], scene: int, count: int, size: int,
           progress: Progress | None = None) -> Image.Image:
    """The strip of `scene` across `runs`: each episode replayed once for its outcome, then its frames."""
    rows = []
    for run in runs:
        if progress:
            progress(f"run {run.id} ({method_label(run.steerer, run.policy)})")
        rows.append(StripRow(run_label(run), replay(engine, run.id, scene, size, count=count)))
    suite = runs[0].suite
    where = "frozen scenes" if runs[0].scene_seed is None else f"scene seed {runs[0].scene_seed}"
    return strip(rows, count, f"{suite}, {where}, scene {scene}: red = constraint violated during the step, "
                              f"green = task succeeded; blue = the plan's predicted path, grey = the path so far")


def video(engine: Any, run: db.Run, scene: int, path: Path, every: int, size: int, fps: int) -> Replay:
    """One episode as MP4 or GIF, a frame every `every` env steps, captioned with method, step and outcome."""
    replayed = replay(engine, run.id, scene, size, every=every)
    outcome, label = replayed.outcome, run_label(run, ", ")
    frames = []
    for step in sorted(replayed.frames):
        hits = sum(1 for s in outcome.violating_steps if s <= step)
        state = f"{hits} violating steps" if hits else "no violation"
        done = " - success" if outcome.success_step is not None and step >= outcome.success_step else ""
        frames.append(captioned(replayed.frames[step], f"{label} | step {step}/{outcome.steps} | {state}{done}",
                                border_colour(outcome, step)))
    write_video(frames, path, fps)
    return replayed


def paired_rows(engine: Any, runs: Sequence[db.Run]) -> tuple[list[str], list[list[str]]] | None:
    """`compare` of the INSPO run among `runs` against each of the others: successes both / only INSPO /
    only the other with McNemar's exact p, the paired score difference with its bootstrap 95% CI."""
    from inspo_bench.report.compare import compare_runs

    inspo = [r for r in runs if r.steerer == "inspo"][:1]
    if not inspo:
        return None
    header = ["against", "scenes", "success both", "only INSPO", "only other", "McNemar p",
              "violated only INSPO", "only other", "McNemar p", "score diff (95% CI)"]
    body = []
    for other in (r for r in runs if r.id != inspo[0].id):
        c = compare_runs(engine, inspo[0].id, other.id)
        lo, hi = c.diff_ci
        body.append([run_label(other, ", ") + f" (run {other.id})", str(c.scenes),
                     str(c.success.both), str(c.success.only_a), str(c.success.only_b), f"{c.success.p_value:.3g}",
                     str(c.violated.only_a), str(c.violated.only_b), f"{c.violated.p_value:.3g}",
                     f"{c.diff:+.1f} [{lo:+.1f}, {hi:+.1f}]"])
    return header, body

