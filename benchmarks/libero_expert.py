"""The scripted LIBERO-Spatial expert's success on each task's first official initial state, one episode
per style seed, at most 220 steps (LIBERO-Spatial's limit).

    python benchmarks/libero_expert.py [--tasks 0,1,...,9] [--seeds 5]

Prints one line per episode (task, style seed, success, steps, the rim side it grasped) and the count per
task; needs the [libero] extra.
"""

from __future__ import annotations

import argparse

import numpy as np

from inspo_bench.tasks.libero_spatial.expert import LiberoExpert, Style, run_expert
from inspo_bench.tasks.libero_spatial.libero import spatial_tasks
from inspo_bench.tasks.libero_spatial.sim import LiberoSim

MAX_STEPS = 220
AWAY = np.array([0.0, 0.0, -1.0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(str(i) for i in range(10)))
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    tasks, total = spatial_tasks(), 0
    for index in (int(v) for v in args.tasks.split(",")):
        sim, solved = LiberoSim(tasks[index], 0.05, False), 0
        for seed in range(args.seeds):
            sim.reset(0, AWAY)
            rng = np.random.default_rng(seed)
            expert = LiberoExpert(Style.sample(rng), rng)
            episode = run_expert(sim, expert, MAX_STEPS)
            solved += episode["success"]
            print(f"task {index} seed {seed}: success {episode['success']}, {episode['steps']} steps, "
                  f"rim side {expert.rim_side:+.0f}", flush=True)
        total += solved
        print(f"task {index}: {solved}/{args.seeds}", flush=True)
    print(f"all: {total}")


if __name__ == "__main__":
    main()
