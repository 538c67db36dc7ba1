"""How far eager INSPO's plans move between torch thread counts: the floor for any other path's agreement.

    python benchmarks/thread_agreement.py [--suite pusht] [--scenes 4] [--steps 12] [--np 32]

Records the suite's first planning calls as `inspo-bench bench` does, plans every one of them eagerly on 1
and on 2 torch threads (reordered float32 sums, nothing else changes), and prints the largest action
difference in world units and how many calls took the same number of iterations.
"""

from __future__ import annotations

import argparse

import torch

from inspo_bench.analysis.probes import record, replay
from inspo_bench.core.spec import load_suite
from inspo_bench.engine.worker import Recipe, Worker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="pusht")
    parser.add_argument("--scenes", type=int, default=4)
    parser.add_argument("--steps", type=int, default=12)
    parser.add_argument("--np", type=int, default=32)
    args = parser.parse_args()
    suite_path = str(load_suite(args.suite).path)
    episodes = record(suite_path, args.scenes, args.steps)
    plans = {}
    for threads in (1, 2):
        torch.set_num_threads(threads)
        worker = Worker(Recipe(suite_path, "inspo", {"np": args.np}))
        plans[threads] = [plan for _, plan in replay(worker, episodes)]
    pairs = list(zip(plans[1], plans[2], strict=True))
    largest = max(float(abs(one.actions - two.actions).max()) for one, two in pairs)
    same = sum(one.info["iterations"] == two.info["iterations"] for one, two in pairs)
    print(f"{args.suite}: eager INSPO (N_p = {args.np}) on 1 against 2 torch threads, {len(pairs)} recorded calls: "
          f"largest action difference {largest:.2e} world units; same iterations in {same}")


if __name__ == "__main__":
    main()
