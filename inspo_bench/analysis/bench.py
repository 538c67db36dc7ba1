"""Planning-latency benchmark: every steerer timed on the same recorded planning problems.

Why recorded problems: the simulator must not be in the timed region, and every method must face
the same states. So the suite's first scenes are played once with INSPO (N_p = 32) and every planning
context is kept (observation history, rollout start state, constraints). Each method then replays
those contexts episode by episode, in order (warm starts behave as in a real episode), with the
episode's seeded noise stream; a few calls are run first as warm-up and discarded.

INSPO's *limit* is the time of the network passes it actually used, measured alone on the same
contexts: (k - 1) batched forward+backward passes plus the final forward pass that finds a feasible
chunk, for the k iterations the step took. Efficiency = limit / measured INSPO time.

The *roofline* compares every method with the machine instead (roofline.py): each replayed call's dense
FLOPs, counted once untimed, over its measured time, against the fp32 GEMM rate measured in the same run.
"""

from __future__ import annotations

import dataclasses
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from inspo_bench.analysis.probes import (
    EncoderProbe,
    Method,
    MethodRun,
    PassProbe,
    Timing,
    fast_label,
    limit_ms,
    method,
    record,
)
from inspo_bench.analysis.roofline import gemm_peak_gflops
from inspo_bench.core.device import CPU, CPU_DEVICE, device_name, resolve_device
from inspo_bench.core.errors import UserError
from inspo_bench.core.parallel import imap_unordered
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import SuiteSpec, load_suite
from inspo_bench.engine.worker import EPISODE_THREADS, init_worker, play_in_worker
from inspo_bench.store.identity import FAST_SUFFIX
from inspo_bench.store.scenestore import suite_scenes

INSPO_KEY = "inspo"  # always compared: the benchmark is about it


def default_methods(np_: int) -> list[Method]:
    """The paper's Table I rows, each at its documented default setting."""
    return [
        method("Drifting (1 NFE)", "none", policy="drifting", key="drifting"),
        method("Diffusion Policy (100 NFE)", "none", policy="diffusion", nfe=100, key="diffusion"),
        method("Flow matching (10 NFE)", "none", policy="flow", nfe=10, key="flow"),
        method("Guided {policy} (10 NFE)", "guided", nfe=10, key="guided-10"),
        method("Guided {policy} (100 NFE)", "guided", nfe=100, key="guided-100"),
        method("Best-of-N (N=32)", "best_of_n", key="best-of-n"),
        method("Action projection (OSQP)", "projection", key="projection"),
        method(inspo_label(np_), "inspo", {"np": np_}, key=INSPO_KEY),
    ]


def compared_methods(config: BenchConfig) -> list[Method]:
    """The paper's rows that --methods keeps (all by default; INSPO always)."""
    return [m for m in default_methods(config.np) if not config.methods or m.key in {*config.methods, INSPO_KEY}]


FIXED_ITERATIONS = 10  # every call of the encode-once comparison runs exactly this many INSPO iterations


@dataclass
class EncodeOnce:
    """INSPO at a fixed number of iterations on an image suite and on its state twin, and one encoder pass:
    the image call should cost the state call plus one encoding, because the observation is encoded once
    per planning call, not once per iteration or particle."""

    state_suite: str
    iterations: int
    image: Timing
    state: Timing
    encode_ms: list[float]

    @property
    def encode(self) -> float:
        return statistics.median(self.encode_ms)

    @property
    def ratio(self) -> float:
        """Image call / (state call + one encoder pass), medians of this one run."""
        return self.image.median / (self.state.median + self.encode)


def state_twin(suite: SuiteSpec) -> SuiteSpec | None:
    """The state suite an image suite's paper table pairs it with (`pusht_image` -> `pusht`), if any."""
    from inspo_bench.core.spec import paper_table

    twin = paper_table(suite.name)
    if suite.obs == "state" or twin == suite.name:
        return None
    try:
        found = load_suite(twin)
    except UserError:
        return None
    return found if found.obs == "state" else None


@dataclass
class InspoScaling:
    np: int
    timing: Timing
    fb_ms: float
    f_ms: float
    fb_flops: int = 0  # per particle: one forward+backward iteration
    f_flops: int = 0  # per particle: one forward-only iteration

    @property
    def limit(self) -> float:
        return statistics.median(limit_ms(self.timing, self.fb_ms, self.f_ms))

    @property
    def efficiency(self) -> float:
        """Time of the unavoidable passes over the measured time, summed over all calls."""
        return sum(limit_ms(self.timing, self.fb_ms, self.f_ms)) / sum(self.timing.ms)

    @property
    def mean_iterations(self) -> float:
        return statistics.fmean(info["iterations"] for info in self.timing.infos)


@dataclass
class Throughput:
    workers: int
    episodes: int
    seconds: float  # first episode start to last episode end (process start-up excluded)
    control_steps: int

    @property
    def episodes_per_min(self) -> float:
        return 60.0 * self.episodes / self.seconds


def throughput(suite_path: str, method: Method, scenes: list[Scene], workers: int,
               device: str = CPU) -> Throughput:
    """Episodes per minute with `workers` processes of one torch thread each, as `run --workers` plays them."""
    recipe = method.recipe(suite_path, device=device)
    results = list(imap_unordered(play_in_worker, scenes, workers, init_worker, (recipe, EPISODE_THREADS)))
    failed = [r for r in results if r.status != "done"]
    if failed:
        raise UserError(f"throughput episode {failed[0].scene_index} failed: {(failed[0].error or '').splitlines()[0]}")
    start = min(r.started for r in results)
    end = max(r.started + r.wall_s for r in results)
    return Throughput(workers, len(results), end - start, sum(r.control_steps for r in results))


@dataclass(frozen=True)
class BenchConfig:
    suite: str = "pusht"
    scenes: int = 4  # recorded episodes
    steps: int = 12  # recorded planning calls per episode
    reps: int = 3  # timed passes over all recorded calls
    warmup: int = 3  # untimed calls first
    threads: int = 2  # torch threads for the latency measurements
    np: int = 32
    np_sweep: tuple[int, ...] = (8, 16, 32, 64, 128, 256)
    workers: tuple[int, ...] = (1, 2)
    throughput_scenes: int = 10
    fast: bool = False  # also time each compared method on the compiled GEMM U-Net (policies/fast.py)
    device: str = CPU  # where every timed method's networks compute (the recording stays on the CPU)
    methods: tuple[str, ...] = ()  # the compared methods' keys (empty: all); INSPO is always timed

    def validate(self) -> None:
        counts = dataclasses.asdict(self)
        for name in ("scenes", "steps", "reps", "threads", "np", "throughput_scenes"):
            if counts[name] < 1:
                raise UserError(f"--{name.replace('_', '-')} must be at least 1, got {counts[name]}")
        if self.warmup < 0:
            raise UserError(f"--warmup must not be negative, got {self.warmup}")
        if min(self.np_sweep, default=2) < 2 or self.np < 2:
            raise UserError("INSPO needs at least 2 particles (--np, --np-sweep)")
        if min(self.workers, default=1) < 1:
            raise UserError("--workers values must be at least 1")
        known = [m.key for m in default_methods(self.np)]
        if unknown := [k for k in self.methods if k not in known]:
            raise UserError(f"--methods: unknown method(s) {', '.join(unknown)} (known: {', '.join(known)})")
        load_suite(self.suite)  # an unknown or broken suite is refused before anything starts
        resolve_device(self.device)


@dataclass
class BenchReport:
    config: BenchConfig
    machine: dict[str, Any]
    latency: list[Timing]
    inspo: InspoScaling
    scaling: list[InspoScaling]
    throughput: list[Throughput]
    encode_once: EncodeOnce | None = None
    peak_gflops: float = float("nan")  # dense fp32 GEMM rate at the timing threads, measured in this run

    def peak_fraction(self, timing: Timing) -> float:
        return timing.gflops / self.peak_gflops

    def median(self, steerer_label_start: str) -> float | None:
        found = [t.median for t in self.latency if t.label.startswith(steerer_label_start)]
        return found[0] if found else None

    def ratios(self) -> dict[str, float]:
        """INSPO's median over each reference's median, all from this one run."""
        ours = self.inspo.timing.median
        refs = {"guided-10": "Guided diffusion (10", "guided-100": "Guided diffusion (100",
                "diffusion-100": "Diffusion Policy", "drifting": "Drifting",
                "guided-flow-10": "Guided flow (10", "flow-10": "Flow matching"}
        return {f"INSPO / {name}": ours / m for name, start in refs.items()
                if (m := self.median(start)) is not None}

    def fast_pairs(self) -> list[tuple[Timing, Timing]]:
        """(eager, --fast) timings of every method timed both ways (none without --fast)."""
        eager = {t.label: t for t in self.latency}
        return [(eager[t.label.removesuffix(FAST_SUFFIX)], t) for t in self.latency
                if t.label.endswith(FAST_SUFFIX) and t.label.removesuffix(FAST_SUFFIX) in eager]

    def fast_agreement(self) -> dict[str, float]:
        """Each method's largest action difference (world units) between its --fast and eager plans of the
        same recorded calls (their first timed pass)."""
        return {e.label: max(float(abs(a - b).max()) for a, b in zip(e.actions, f.actions, strict=True))
                for e, f in self.fast_pairs() if f.actions}

    def fast_speedups(self) -> dict[str, float]:
        """Each method's eager median over its --fast median, from this one run (empty without --fast)."""
        return {e.label: e.median / f.median for e, f in self.fast_pairs()}


def run_benchmark(config: BenchConfig, on_stage: Callable[[str], None] = lambda _: None) -> BenchReport:
    """Record the planning problems; time every method, INSPO's passes alone and N_p scaling; throughput.

    The timed passes are interleaved (every method once, then again, `reps` times), so a slow spell of a
    shared machine hits all methods alike and the ratios stay meaningful.
    """
    config.validate()
    suite = load_suite(config.suite)
    suite_path = str(suite.path)
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(config.threads)
    try:
        on_stage(f"recording {config.scenes} episodes")
        episodes = record(suite_path, config.scenes, config.steps)
        methods = [m for m in (m.on(suite) for m in bench_methods(config)) if m.available(suite)]
        device, target = config.device, resolve_device(config.device)
        runs = {m.label: MethodRun(suite_path, m, device=device) for m in methods}
        compared = {m.on(suite).label for m in compared_methods(config)}  # the sweep's extra N_p stay eager
        fast_runs = {m.label: MethodRun(suite_path, m, True, device) for m in methods if m.label in compared} \
            if config.fast else {}
        probes = {n: PassProbe(suite_path, n, device) for n in sorted({*config.np_sweep, config.np})}
        timed = [(label, item, episodes) for label, item in
                 [*runs.items(), *((fast_label(label), run) for label, run in fast_runs.items()),
                  *((f"INSPO passes alone, Np={n}", p) for n, p in probes.items())]]
        twin = state_twin(suite)
        if twin is not None:
            on_stage(f"recording {config.scenes} episodes of {twin.name}")
            twin_episodes = record(str(twin.path), config.scenes, config.steps)
            fixed = method("fixed", "inspo", {"np": config.np, "kmin": FIXED_ITERATIONS, "kmax": FIXED_ITERATIONS})
            image_run = MethodRun(suite_path, fixed, device=device)
            encode_once = {"image": image_run, "state": MethodRun(str(twin.path), fixed, device=device),
                           "encoder": EncoderProbe(image_run.worker.policy, image_run.worker.device)}
            timed += [(f"INSPO {FIXED_ITERATIONS} iterations, {suite.name}", encode_once["image"], episodes),
                      (f"INSPO {FIXED_ITERATIONS} iterations, {twin.name}", encode_once["state"], twin_episodes),
                      ("encoder alone", encode_once["encoder"], episodes)]
        for _, item, recorded in timed:
            item.warm_up(recorded, config.warmup)
        on_stage(f"fp32 GEMM peak, {config.threads} threads" if device == CPU else f"fp32 GEMM peak, {device}")
        peaks = [gemm_peak_gflops(device=target)]
        for rep in range(config.reps):
            for label, item, recorded in timed:
                on_stage(f"pass {rep + 1}/{config.reps}: {label}")
                item.run_once(recorded)
        peaks.append(gemm_peak_gflops(device=target))
        on_stage("counting FLOPs")
        for _, item, recorded in timed:
            if item not in fast_runs.values():
                item.count(recorded)
        for label, run in fast_runs.items():  # the same calls, the same arithmetic: the eager counts
            run.timing.flops = runs[label].timing.flops
        scaling = {n: InspoScaling(n, runs[inspo_label(n)].timing, statistics.median(p.fb_ms),
                                   statistics.median(p.f_ms), p.fb_flops, p.f_flops) for n, p in probes.items()}
        scenes, _ = suite_scenes(suite, config.throughput_scenes, None)
        rates = []
        for workers in config.workers:
            on_stage(f"throughput, {workers} worker(s) x {EPISODE_THREADS} thread")
            rates.append(throughput(suite_path, method("INSPO", "inspo", {"np": config.np}), scenes, workers, device))
    finally:
        torch.set_num_threads(previous_threads)
    latency = [run.timing for m in compared_methods(config) for run in (runs.get(m.on(suite).label),
                                                                            fast_runs.get(m.on(suite).label)) if run]
    once = None if twin is None else EncodeOnce(twin.name, FIXED_ITERATIONS, encode_once["image"].timing,
                                                encode_once["state"].timing, encode_once["encoder"].ms)
    return BenchReport(config, machine(config.threads, target), latency, scaling[config.np],
                       [scaling[n] for n in sorted(set(config.np_sweep))], rates, once, max(peaks))


def inspo_label(np_: int) -> str:
    return f"INSPO (Np={np_})"


def bench_methods(config: BenchConfig) -> list[Method]:
    """The comparison's methods, then INSPO at every other N_p of the sweep."""
    extra = [method(inspo_label(n), "inspo", {"np": n}) for n in sorted(set(config.np_sweep)) if n != config.np]
    return compared_methods(config) + extra


def stage_count(config: BenchConfig) -> int:
    """How many times run_benchmark calls on_stage (for a progress bar)."""
    suite = load_suite(config.suite)
    twin = state_twin(suite) is not None
    methods = sum(m.available(suite) for m in bench_methods(config)) + \
        config.fast * sum(m.available(suite) for m in compared_methods(config))
    per_rep = methods + len({*config.np_sweep, config.np}) + 3 * twin
    return 3 + twin + config.reps * per_rep + len(config.workers)


def machine(threads: int, device: torch.device = CPU_DEVICE) -> dict[str, Any]:
    from inspo_bench.core import provenance

    return {"host": provenance.host(), "cpu": provenance.cpu_model(), "torch_threads": threads,
            "device": device_name(device), "versions": provenance.versions(),
            "git_rev": provenance.git_rev()}
