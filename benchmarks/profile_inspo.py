"""Where INSPO's planning time goes: torch.profiler over replayed Push-T planning calls.

    python benchmarks/profile_inspo.py [--np 32] [--threads 2] [--scenes 2] [--steps 12] [--fast]

Prints, first from a replay without the profiler, the wall-clock milliseconds per planning call spent in each
region and in the whole call; then the profiler's operator table (self CPU time) and each region's share of
the CPU time. Eager, the regions are the policy network's forward calls, the cost (rollout + constraints), the
backward pass and the step; with `--fast`, INSPO's two compiled graphs (steer/passes.py: the joint graph of
value, chunks and noise gradient, and the check graph without gradients) and the step.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import torch
from torch.profiler import ProfilerActivity, profile, record_function

import inspo_bench.steer.inspo as inspo_module
from inspo_bench.analysis.probes import record, replay
from inspo_bench.core.spec import load_suite
from inspo_bench.engine.worker import Recipe, Worker
from inspo_bench.steer.passes import EagerPasses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--np", type=int, default=32)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--scenes", type=int, default=2)
    parser.add_argument("--steps", type=int, default=12)
    parser.add_argument("--fast", action="store_true", help="the policy's U-Net as --fast compiles it")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    suite_path = str(load_suite("pusht").path)
    episodes = record(suite_path, args.scenes, args.steps)
    worker = Worker(Recipe(suite_path, "inspo", {"np": args.np}, fast=args.fast))
    totals: dict[str, float] = defaultdict(float)
    _label(worker, totals)
    list(replay(worker, episodes))  # warm-up (and, with --fast, the compiles)
    totals.clear()
    calls = sum(1 for _ in replay(worker, episodes))
    print("wall ms per planning call: " + ", ".join(f"{name} {1e3 * spent / calls:.2f}"
                                                    for name, spent in totals.items()))
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        list(replay(worker, episodes))
    events = prof.key_averages()
    print(events.table(sort_by="self_cpu_time_total", row_limit=20))
    total = sum(e.self_cpu_time_total for e in events)
    for name in [n for n in totals if n != "planning call"]:
        spent = sum(e.cpu_time_total for e in events if e.key == name)
        print(f"{name:>18}: {100 * spent / total:5.1f}% of CPU time")


def _label(worker: Worker, totals: dict[str, float]) -> None:
    """Wrap each region and the whole planning call in named profiler ranges that also add up their
    wall-clock seconds in `totals`."""
    steerer = worker.steerer
    passes = steerer.passes
    if isinstance(passes, EagerPasses):
        worker.policy.sample = _labelled("network forward", worker.policy.sample, totals)
        inspo_module.chunk_cost = _labelled("cost", inspo_module.chunk_cost, totals)
        passes.noise_gradient = _labelled("autograd backward", passes.noise_gradient, totals)
    else:
        passes.joint = _labelled("joint graph", passes.joint, totals)
        passes.value = _labelled("check graph", passes.value, totals)
    steerer.step = _labelled("step", steerer.step, totals)
    steerer.plan = _labelled("planning call", steerer.plan, totals)


def _labelled(name: str, fn: Callable[..., Any], totals: dict[str, float]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        with record_function(name):
            result = fn(*args, **kwargs)
        totals[name] += time.perf_counter() - start
        return result

    return wrapper


if __name__ == "__main__":
    main()
