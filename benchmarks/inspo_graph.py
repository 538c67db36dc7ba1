"""What INSPO's fast iteration would cost as one compiled graph: network, cost and noise gradient together.

    python benchmarks/inspo_graph.py [--scenes 2] [--steps 12] [--threads 2] [--rounds 5]

On recorded Push-T planning calls, N_p = 32, times in one process, interleaved:
- `--fast` as shipped: INSPO's own `evaluate` (the compiled U-Net, then the cost in eager mode) with
  `descend` (autograd's backward and the step), and `evaluate` without gradients (the last iteration);
- one graph: J's value, the chunks and the noise gradient from `torch.func.grad_and_value` over the
  uncompiled GEMM U-Net and the cost, compiled by inductor, and the same forward without gradients.
The graph is compiled per scene: the constraints' geometry is Python numbers, which inductor specializes
on (a shipped version would pass it as tensors). Prints medians per call and the gradients' difference.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch

from inspo_bench.bench import bound_calls, record
from inspo_bench.policies.fast import accelerate
from inspo_bench.spec import load_suite
from inspo_bench.worker import Recipe, Worker


def contexts(worker: Worker, suite_path: str, scenes: int, steps: int) -> list[Any]:
    """The recorded calls, bound to the worker's policy; each call's observation encoded up front."""
    bound = [call for episode in record(suite_path, scenes, steps) for call in bound_calls(worker, episode)]
    for call in bound:
        call.cond  # noqa: B018 (a cached property: encoded outside every timed region)
    return bound


def one_graph(worker: Worker) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """(value and gradient, forward) of J as compiled functions of (x, ctx): INSPO's own `evaluate`, summed
    over the finite particles as its `descend` does."""
    evaluate = worker.steerer.evaluate

    def objective(x: torch.Tensor, ctx: Any) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        actions, cost, total = evaluate(ctx, x)
        return total.where(torch.isfinite(total), 0.0).sum(), (actions, cost.exec_violation)

    joint = torch.compile(torch.func.grad_and_value(objective, has_aux=True), dynamic=False)
    return joint, torch.compile(objective, dynamic=False)


def shipped_passes(worker: Worker) -> dict[str, Callable[[torch.Tensor, Any], Any]]:
    steerer = worker.steerer

    def gradient_iteration(x: torch.Tensor, ctx: Any) -> Any:
        x = x.clone().requires_grad_(True)
        _, _, total = steerer.evaluate(ctx, x)
        return steerer.descend(x, total)

    def last_iteration(x: torch.Tensor, ctx: Any) -> Any:
        with torch.no_grad():
            return steerer.evaluate(ctx, x)

    return {"--fast: evaluate + descend": gradient_iteration, "--fast: evaluate, no gradient": last_iteration}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=2)
    parser.add_argument("--steps", type=int, default=12)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    suite_path = str(load_suite("pusht").path)
    fast = Worker(Recipe(suite_path, "inspo", {"np": 32}, fast=True))
    graph = Worker(Recipe(suite_path, "inspo", {"np": 32}))
    accelerate(graph.policy, compile_net=False)
    joint, forward = one_graph(graph)

    def joint_forward(x: torch.Tensor, ctx: Any) -> Any:
        with torch.no_grad():
            return forward(x, ctx)

    methods = {name: (fast, fn) for name, fn in shipped_passes(fast).items()}
    methods |= {"one graph: value + gradient": (graph, joint), "one graph: forward": (graph, joint_forward)}
    calls = {worker: contexts(worker, suite_path, args.scenes, args.steps) for worker in (fast, graph)}
    x = torch.randn(32, *fast.policy.noise_shape, generator=torch.Generator().manual_seed(0))
    start = time.perf_counter()
    for worker, fn in methods.values():  # compile: once per scene for the one graph
        for ctx in calls[worker]:
            fn(x, ctx)
    print(f"compiled and warmed up in {time.perf_counter() - start:.0f} s")
    reference = methods["--fast: evaluate + descend"][1](x, calls[fast][0])[0]
    print(f"one graph's step against --fast's: largest difference "
          f"{(x - fast.steerer.config.eta * joint(x, calls[graph][0])[0] - reference).abs().max().item():.1e}")
    samples: dict[str, list[float]] = {name: [] for name in methods}
    for _ in range(args.rounds):
        for name, (worker, fn) in methods.items():
            for ctx in calls[worker]:
                tic = time.perf_counter()
                fn(x, ctx)
                samples[name].append(1e3 * (time.perf_counter() - tic))
    for name, values in samples.items():
        print(f"{name:32s} median {statistics.median(values):6.2f} ms over {len(values)} calls")


if __name__ == "__main__":
    main()
