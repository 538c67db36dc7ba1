"""Stored episodes played again, for pictures: the run's recipe, the scene and its seed, frames on request.

Nothing is taken from a finished run's memory: the run row names the suite, steerer, parameters, policy
and checkpoint digest, the scene set gives the scene, and the episode is re-simulated with one torch
thread exactly as `run` played it. A replay whose outcome (score, violating steps, length) differs from
the stored row is an error, never a picture. Frames are cached on disk by run configuration, scene, size
and step with the stored outcome they were made from, so a second figure or report of the same episodes
renders nothing.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image, UnidentifiedImageError
from sqlalchemy import select
from sqlalchemy.orm import Session

from inspo_bench.core.errors import UserError
from inspo_bench.core.home import results_dir
from inspo_bench.core.provenance import git_rev, host
from inspo_bench.core.registry import make_steerer
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import load_suite
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.core.task import Pictured, StepOutcome
from inspo_bench.engine.episode import EpisodeResult
from inspo_bench.engine.worker import Recipe, Worker, episode_threads
from inspo_bench.store import db
from inspo_bench.store.identity import stored_upgrade, variant_label
from inspo_bench.store.scenestore import suite_scenes

VIEW_VERSION = 1  # bump when a task's debug view changes, so cached frames are drawn again


def frame_cache() -> Path:
    return Path(os.environ.get("INSPO_FRAME_CACHE") or results_dir() / "cache" / "frames")


@dataclass
class Outcome:
    """What an episode did, step by step, as far as pictures need it (env steps counted from 1)."""

    steps: int
    task_score: float
    violating_steps: list[int] = field(default_factory=list)
    success_step: int | None = None

    @property
    def violated(self) -> bool:
        return bool(self.violating_steps)

    @property
    def violation_steps(self) -> int:
        return len(self.violating_steps)

    @property
    def first_violation(self) -> int | None:
        return self.violating_steps[0] if self.violating_steps else None


@dataclass
class Replay:
    outcome: Outcome
    frames: dict[int, np.ndarray]  # env step (0: before the first action) -> (size, size, 3) uint8


class FrameRecorder:
    """An episode observer that renders the task's debug view at the wanted env steps (and at the first
    violating step and at success), with the current plan's predicted path and the path executed so far;
    it also notes the steps that violated and the step of success, which the episode's result does not."""

    def __init__(self, task: Any, size: int, wanted: Callable[[int], bool]) -> None:
        self.task, self.size, self.wanted = task, size, wanted
        self.frames: dict[int, np.ndarray] = {}
        self.executed: list[np.ndarray] = []
        self.planned_points: np.ndarray | None = None
        self.violating_steps: list[int] = []
        self.success_step: int | None = None

    def planned(self, ctx: PlanContext, plan: Plan) -> None:
        with torch.no_grad():
            self.planned_points = ctx.predict(torch.as_tensor(plan.actions, dtype=torch.float32)[None])[0].numpy()
        if 0 not in self.frames and not self.executed and self.wanted(0):
            self._render(0)

    def stepped(self, env_step: int, outcome: StepOutcome) -> None:
        if outcome.features is not None:
            self.executed.append(np.asarray(outcome.features))
        if outcome.violated:
            self.violating_steps.append(env_step)
        first_success = outcome.success and self.success_step is None
        if first_success:
            self.success_step = env_step
        if self.wanted(env_step) or first_success or self.violating_steps == [env_step]:
            self._render(env_step)

    def _render(self, env_step: int) -> None:
        executed = np.stack(self.executed) if self.executed else np.zeros((0, 1, 2))
        self.frames[env_step] = self.task.debug_frame(self.size, self.planned_points, executed)


def load_run(engine: Any, run_id: int) -> tuple[db.Run, dict[int, db.Episode]]:
    with Session(engine) as session:
        run = session.get(db.Run, run_id)
        if run is None:
            raise UserError(f"no run {run_id} in the database")
        episodes = {e.scene_index: e for e in session.scalars(select(db.Episode).where(db.Episode.run_id == run_id))}
        session.expunge_all()
    return run, episodes


def _upgraded(run: db.Run) -> dict[str, Any] | None:
    """The run's stored config in today's form, or None where today's steerer cannot stand for it."""
    return stored_upgrade(make_steerer(run.steerer, load_suite(run.suite), {}))(run.config)


def replayable(run: db.Run) -> bool:
    """Whether today's steerer can stand for the run's (same version; parameters added since are known)."""
    try:
        return _upgraded(run) is not None
    except UserError:
        return False


def recipe_of(run: db.Run) -> Recipe:
    """The run's recipe; parameters added since it was stored get the values it planned with."""
    upgraded = _upgraded(run)
    if upgraded is None:
        raise UserError(f"run {run.id} was made by another version of steerer '{run.steerer}': it cannot be replayed")
    return Recipe.of_run(run, upgraded["params"])


def _worker_for(run: db.Run) -> Worker:
    recipe = recipe_of(run)
    try:
        worker = Worker(recipe)
    except FileNotFoundError as exc:
        raise UserError(f"run {run.id}: its policy '{run.policy}' cannot be loaded ({exc})") from None
    except UserError as exc:  # e.g. a --device cuda run on a machine without one: it would not plan as it did
        raise UserError(f"run {run.id} (planned with{variant_label(run.config) or ' the eager path on the CPU'}) "
                        f"cannot be replayed as it ran: {exc}") from None
    if run.checkpoint_sha256 and worker.policy.digest != run.checkpoint_sha256:
        raise UserError(f"run {run.id} used checkpoint {run.checkpoint_sha256[:12]}..., the policy '{run.policy}' "
                        f"here is {str(worker.policy.digest)[:12]}...: that checkpoint is missing, no replay")
    if run.nfe is not None and worker.policy.nfe != run.nfe:
        raise UserError(f"run {run.id} sampled with {run.nfe} steps, the policy here with {worker.policy.nfe}")
    if worker.suite.semantic() != run.config.get("suite"):
        raise UserError(f"run {run.id}: suite '{run.suite}' has changed since the run; it cannot be replayed")
    return worker


def scene_of(worker: Worker, run: db.Run, scene_index: int) -> Scene:
    n = scene_index + 1 if run.scene_seed is not None else None  # generated scenes depend on (seed, index) only
    scenes, scene_set = suite_scenes(worker.suite, n, run.scene_seed)
    if scene_set != run.config.get("scenes") or not 0 <= scene_index < len(scenes):
        raise UserError(f"scene {scene_index} is not in run {run.id}'s scene set")
    return scenes[scene_index]


def evenly_spaced(last_step: int, count: int) -> list[int]:
    return sorted({round(float(s)) for s in np.linspace(0, last_step, count)})


def replay(engine: Any, run_id: int, scene_index: int, size: int, every: int | None = None,
           count: int | None = None) -> Replay:
    """Frames of one stored episode from the cache or re-simulated: every `every` env steps or `count` evenly
    spaced ones; always also at the first violating step and at success."""
    run, episodes = load_run(engine, run_id)
    episode = episodes.get(scene_index)
    if episode is None or episode.status != "done":
        raise UserError(f"run {run_id} has no finished episode for scene {scene_index} "
                        f"(its scenes: {_ranges(sorted(episodes))})")
    wanted_steps = set(evenly_spaced(episode.steps or 0, count) if count else ())
    folder = frame_cache() / f"v{VIEW_VERSION}" / run.config_hash[:16] / f"scene{scene_index}" / f"px{size}"
    cached = _read_cache(folder, _stored(episode))
    if cached is not None:
        outcome, files = cached
        want = wanted_steps | _extra_steps(outcome) | (set(range(0, outcome.steps + 1, every)) if every else set())
        frames = _load_frames(files, {s for s in want if s <= outcome.steps})
        if frames is not None:
            return Replay(outcome, frames)
    worker = _worker_for(run)
    if not isinstance(worker.task, Pictured):
        raise UserError(f"task '{worker.suite.task}' has no debug view (Task.debug_frame): it cannot be pictured")
    scene = scene_of(worker, run, scene_index)
    if scene.seed != episode.seed:
        raise UserError(f"run {run_id} scene {scene_index}: the stored seed {episode.seed} is not the scene's "
                        f"{scene.seed}; the scene set has changed")
    recorder = FrameRecorder(worker.task, size, lambda s: s in wanted_steps or bool(every and s % every == 0))
    with episode_threads():
        result = worker.play(scene, observer=recorder)
    _check_reproduced(run, episode, result)
    outcome = Outcome(result.steps, result.task_score, recorder.violating_steps, recorder.success_step)
    _write_cache(folder, outcome, recorder.frames, _stored(episode))
    return Replay(outcome, recorder.frames)


def _extra_steps(outcome: Outcome) -> set[int]:
    return {s for s in (outcome.first_violation, outcome.success_step) if s is not None}


def _check_reproduced(run: db.Run, episode: db.Episode, result: EpisodeResult) -> None:
    if result.status != "done":
        raise UserError(f"replay of run {run.id} scene {episode.scene_index} failed: "
                        f"{(result.error or '').splitlines()[0]}")
    stored = tuple(_stored(episode)[:3])
    replayed = (round(result.task_score, 6), result.violation_steps, result.steps)
    if stored != replayed:
        where = f"on {run.host}, this is {host()}" if run.host != host() else \
            f"on this kind of machine, at git revision {(run.git_rev or '?')[:12]}, this is {(git_rev() or '?')[:12]}"
        raise UserError(f"replay of run {run.id} scene {episode.scene_index} did not reproduce the stored episode "
                        f"(task score, violating steps, steps: {replayed} here, {stored} stored; the run was made "
                        f"{where})")


def _stored(episode: db.Episode) -> list[Any]:
    """What a cached replay must match: the stored task score, violating steps, length and seed."""
    return [round(episode.task_score or 0.0, 6), episode.violation_steps, episode.steps, episode.seed]


def _read_cache(folder: Path, stored: list[Any]) -> tuple[Outcome, dict[int, Path]] | None:
    """The cached outcome and frame files, if they were made from an episode that matches `stored`."""
    try:
        data = json.loads((folder / "outcome.json").read_text())
        if data.pop("stored", None) != stored:
            return None
        outcome = Outcome(**data)
    except (OSError, ValueError, TypeError):
        return None
    return outcome, {int(p.stem): p for p in folder.glob("*.png") if p.stem.isdigit()}


def _load_frames(files: dict[int, Path], steps: set[int]) -> dict[int, np.ndarray] | None:
    """Every wanted frame from the cache, or None (a missing or unreadable file: simulate again)."""
    if not steps <= set(files):
        return None
    try:
        frames = {}
        for step in sorted(steps):
            with Image.open(files[step]) as image:
                frames[step] = np.asarray(image.convert("RGB"))
        return frames
    except (OSError, UnidentifiedImageError):
        return None


def _write_cache(folder: Path, outcome: Outcome, frames: dict[int, np.ndarray], stored: list[Any]) -> None:
    """Each file written whole or not at all (a temporary file, then renamed), the outcome last."""
    folder.mkdir(parents=True, exist_ok=True)
    for step, frame in frames.items():
        _atomic(folder / f"{step}.png", lambda path, frame=frame: Image.fromarray(frame).save(path, format="PNG"))
    text = json.dumps({**asdict(outcome), "stored": stored})
    _atomic(folder / "outcome.json", lambda path: path.write_text(text))


def _atomic(path: Path, write: Callable[[Path], None]) -> None:
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(temporary)
    os.replace(temporary, path)


def _ranges(indices: list[int]) -> str:
    if not indices:
        return "none"
    return f"{indices[0]}-{indices[-1]}" if indices == list(range(indices[0], indices[-1] + 1)) else \
        ", ".join(map(str, indices))
