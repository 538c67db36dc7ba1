"""What the latency bench times: recorded planning problems, and the probes replayed on them.

Every probe has the same three steps (the `Probe` protocol): `warm_up` (untimed calls that compile and fill
caches), `run_once` (one timed pass over every recorded call) and `count` (the calls' FLOPs, untimed). The
bench (bench.py) interleaves the probes' passes, so the machine's drift touches every method alike.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import torch

from inspo_bench.analysis.roofline import count_flops
from inspo_bench.core.device import CPU, synchronize
from inspo_bench.core.errors import UserError
from inspo_bench.core.registry import default_policy, steerer_class
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import SuiteSpec, load_suite
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.engine.episode import play_episode
from inspo_bench.engine.worker import Recipe, Worker
from inspo_bench.steer.inspo import InspoSteerer
from inspo_bench.store.identity import FAST_SUFFIX
from inspo_bench.store.scenestore import suite_scenes

RECORDED_WITH = {"np": 32}  # the planner whose episodes define the recorded problems, whatever --np is


@dataclass(frozen=True)
class Method:
    """A labelled row of the comparison: its worker's Recipe on whichever suite is benchmarked."""

    label: str  # may name the policy it runs: "Guided {policy} (10 NFE)"
    run: Recipe  # its suite_path is filled in per suite
    key: str = ""  # its name for --methods

    def recipe(self, suite_path: str, fast: bool = False, device: str = CPU) -> Recipe:
        return dataclasses.replace(self.run, suite_path=suite_path, fast=fast, device=device)

    def policy(self, suite: SuiteSpec) -> str:
        return self.run.policy or default_policy(steerer_class(self.run.steerer), suite)

    def available(self, suite: SuiteSpec) -> bool:
        """Whether the suite ships this method's policy (a suite without a diffusion policy skips its rows)."""
        return self.policy(suite) in suite.policies

    def on(self, suite: SuiteSpec) -> Method:
        """The method as run on the suite: its label names the policy it steers there."""
        return dataclasses.replace(self, label=self.label.format(policy=self.policy(suite)))


def method(label: str, steerer: str, params: dict[str, Any] | None = None, policy: str | None = None,
           nfe: int | None = None, key: str = "") -> Method:
    return Method(label, Recipe("", steerer, params or {}, policy, False, nfe), key)


def fast_label(label: str) -> str:
    return label + FAST_SUFFIX



class Probe(Protocol):
    """Something the bench times on the recorded calls."""

    def warm_up(self, episodes: list[RecordedEpisode], calls: int) -> None: ...

    def run_once(self, episodes: list[RecordedEpisode]) -> None: ...

    def count(self, episodes: list[RecordedEpisode]) -> None: ...


@dataclass
class RecordedEpisode:
    scene: Scene
    contexts: list[PlanContext]


@dataclass
class Timing:
    label: str
    ms: list[float]  # one per timed planning call
    infos: list[dict[str, Any]]
    flops: list[int] = dataclasses.field(default_factory=list)  # one per recorded call, counted untimed
    actions: list[Any] = dataclasses.field(default_factory=list)  # each recorded call's plan, first pass only

    @property
    def gflop_per_call(self) -> float:
        return statistics.fmean(self.flops) / 1e9 if self.flops else float("nan")

    @property
    def gflops(self) -> float:
        """Achieved rate: the mean call's FLOPs over the mean call's time (every pass replays every call)."""
        return self.gflop_per_call / (statistics.fmean(self.ms) / 1e3) if self.flops else float("nan")

    @property
    def median(self) -> float:
        return statistics.median(self.ms)

    @property
    def p90(self) -> float:
        return percentile(self.ms, 90)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    rank = (len(ordered) - 1) * q / 100
    low = int(rank)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (rank - low)


class _Recorder:
    """An episode observer that keeps the first `keep` planning contexts the steerer was handed."""

    def __init__(self, keep: int) -> None:
        self.keep = keep
        self.contexts: list[PlanContext] = []

    def planned(self, ctx: PlanContext, plan: Plan) -> None:
        if len(self.contexts) < self.keep:
            self.contexts.append(ctx)

    def stepped(self, env_step: int, outcome: Any) -> None:
        """Nothing: only the planning problems are recorded."""


def record(suite_name: str, n_scenes: int, steps: int) -> list[RecordedEpisode]:
    """Play the first scenes with INSPO (Np 32, eager) and keep the first `steps` planning contexts of each:
    the same problems whether the methods are then timed eager or --fast."""
    suite = load_suite(suite_name)
    worker = Worker(Recipe(str(suite.path), "inspo", RECORDED_WITH))
    scenes, _ = suite_scenes(suite, n_scenes, None)
    episodes = []
    for scene in scenes:
        recorder = _Recorder(steps)
        result = play_episode(worker.task, worker.policy, worker.steerer, scene, suite, observer=recorder)
        if result.status != "done":
            raise UserError(f"recording scene {scene.index} failed: {(result.error or '').splitlines()[0]}")
        episodes.append(RecordedEpisode(scene, recorder.contexts))
    return episodes


def bound_calls(worker: Worker, episode: RecordedEpisode) -> Iterator[PlanContext]:
    """The episode's recorded contexts as planning calls of this worker's policy and device, drawing their
    noise from one stream seeded by the scene, as the runner does."""
    generator = torch.Generator().manual_seed(episode.scene.seed)
    for ctx in episode.contexts:
        yield dataclasses.replace(ctx, policy=worker.policy, generator=generator, device=worker.device)


def replay(worker: Worker, episodes: list[RecordedEpisode]) -> Iterator[tuple[float, Plan]]:
    """(seconds, plan) for every recorded context, episode by episode, as the runner would call it."""
    for episode in episodes:
        worker.steerer.reset()
        for call in bound_calls(worker, episode):
            tic = time.perf_counter()
            plan = worker.steerer.plan(call)
            yield time.perf_counter() - tic, plan


class MethodRun:
    """One method's worker and the timings of all its replayed calls."""

    def __init__(self, suite_path: str, method: Method, fast: bool = False, device: str = CPU) -> None:
        self.worker = Worker(method.recipe(suite_path, fast, device))
        self.timing = Timing(fast_label(method.label) if fast else method.label, [], [])

    def warm_up(self, episodes: list[RecordedEpisode], calls: int) -> None:
        for _ in zip(range(calls), replay(self.worker, episodes), strict=False):
            pass

    def run_once(self, episodes: list[RecordedEpisode]) -> None:
        first = not self.timing.ms
        for seconds, plan in replay(self.worker, episodes):
            self.timing.ms.append(1e3 * seconds)
            self.timing.infos.append(plan.info)
            if first:
                self.timing.actions.append(plan.actions)

    def count(self, episodes: list[RecordedEpisode]) -> None:
        """Every recorded call's FLOPs, replayed once more untimed (the same calls: same seeds and resets)."""
        calls = replay(self.worker, episodes)
        while True:
            found, flops = count_flops(lambda: next(calls, None))
            if found is None:
                return
            self.timing.flops.append(flops)


class PassProbe:
    """INSPO's two kinds of iteration alone, on every recorded context: forward+backward, and forward only."""

    def __init__(self, suite_path: str, np_: int, device: str = CPU) -> None:
        self.np = np_
        self.worker = Worker(Recipe(suite_path, "inspo", {"np": np_}, device=device))
        self.fb_ms: list[float] = []
        self.f_ms: list[float] = []
        self.fb_flops = self.f_flops = 0  # per particle, on the first recorded context
        generator = torch.Generator().manual_seed(0)
        self.noise = torch.randn((np_, *self.worker.policy.noise_shape), generator=generator).to(self.worker.device)

    def _context(self, ctx: PlanContext) -> PlanContext:
        return dataclasses.replace(ctx, policy=self.worker.policy, device=self.worker.device)

    def _passes(self, ctx: PlanContext) -> tuple[float, float]:
        steerer: InspoSteerer = self.worker.steerer
        ctx, device = self._context(ctx), self.worker.device
        tic = time.perf_counter()
        steerer.gradient_pass(ctx, self.noise)
        synchronize(device)
        middle = time.perf_counter()
        steerer.forward_pass(ctx, self.noise)
        synchronize(device)
        return middle - tic, time.perf_counter() - middle

    def warm_up(self, episodes: list[RecordedEpisode], calls: int) -> None:
        for ctx in [c for e in episodes for c in e.contexts][:calls]:
            self._passes(ctx)

    def count(self, episodes: list[RecordedEpisode]) -> None:
        steerer: InspoSteerer = self.worker.steerer
        ctx = self._context(episodes[0].contexts[0])
        self.fb_flops = count_flops(lambda: steerer.gradient_pass(ctx, self.noise))[1] // self.np
        self.f_flops = count_flops(lambda: steerer.forward_pass(ctx, self.noise))[1] // self.np

    def run_once(self, episodes: list[RecordedEpisode]) -> None:
        for episode in episodes:
            for ctx in episode.contexts:
                fb, f = self._passes(ctx)
                self.fb_ms.append(1e3 * fb)
                self.f_ms.append(1e3 * f)


def limit_ms(timing: Timing, fb_ms: float, f_ms: float) -> list[float]:
    """Per call: (k - 1) forward+backward passes and one forward pass, for the k iterations it used."""
    return [(info["iterations"] - 1) * fb_ms + f_ms for info in timing.infos]


class EncoderProbe:
    """The policy's observation encoding alone, once per recorded context (what a planning call adds)."""

    def __init__(self, policy: Any, device: torch.device) -> None:
        self.policy, self.device = policy, device
        self.ms: list[float] = []

    def warm_up(self, episodes: list[RecordedEpisode], calls: int) -> None:
        for ctx in [c for e in episodes for c in e.contexts][:calls]:
            self._encode(ctx)

    def _encode(self, ctx: PlanContext) -> float:
        tic = time.perf_counter()
        _ = dataclasses.replace(ctx, policy=self.policy, device=self.device).cond  # encodes, as a planning call does
        synchronize(self.device)
        return time.perf_counter() - tic

    def run_once(self, episodes: list[RecordedEpisode]) -> None:
        self.ms += [1e3 * self._encode(ctx) for episode in episodes for ctx in episode.contexts]

    def count(self, episodes: list[RecordedEpisode]) -> None:
        """Nothing: the encoder is timed for the encode-once comparison only."""
