"""Where INSPO's planning time goes: torch.profiler over replayed Push-T planning calls.

    python benchmarks/profile_inspo.py [--np 32] [--threads 2] [--scenes 2] [--steps 12]

Prints the operator table (self CPU time) and the share of the time spent in the policy network,
the cost (rollout + constraints), the backward pass and everything else.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import torch
from torch.profiler import ProfilerActivity, profile, record_function

import inspo_bench.steer.inspo as inspo_module
from inspo_bench.bench import record, replay
from inspo_bench.spec import load_suite
from inspo_bench.worker import Recipe, Worker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--np", type=int, default=32)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--scenes", type=int, default=2)
    parser.add_argument("--steps", type=int, default=12)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    suite_path = str(load_suite("pusht").path)
    episodes = record(suite_path, args.scenes, args.steps)
    worker = Worker(Recipe(suite_path, "inspo", {"np": args.np}))
    _label(worker)
    list(replay(worker, episodes))  # warm-up
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        list(replay(worker, episodes))
    events = prof.key_averages()
    print(events.table(sort_by="self_cpu_time_total", row_limit=20))
    total = sum(e.self_cpu_time_total for e in events)
    for name in ("network forward", "cost", "autograd backward"):
        spent = sum(e.cpu_time_total for e in events if e.key == name)
        print(f"{name:>18}: {100 * spent / total:5.1f}% of CPU time")


def _label(worker: Worker) -> None:
    """Wrap the network call, the cost and the backward pass (all of it) in named profiler ranges."""
    worker.policy.sample = _labelled("network forward", worker.policy.sample)
    inspo_module.chunk_cost = _labelled("cost", inspo_module.chunk_cost)
    worker.steerer.descend = _labelled("autograd backward", worker.steerer.descend)


def _labelled(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with record_function(name):
            return fn(*args, **kwargs)

    return wrapper


if __name__ == "__main__":
    main()
