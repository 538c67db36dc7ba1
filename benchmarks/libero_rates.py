"""What LIBERO-Spatial costs here: building a task's world, loading an initial state, a control step without
rendering, and one policy observation (both 128 px cameras, rendered from the state).

    python benchmarks/libero_rates.py [--tasks 0,4,9] [--steps 100] [--frames 20]

Medians over --steps control steps (gentle random deltas from the first official initial state) and over
--frames observations; needs the [libero] extra.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from inspo_bench.tasks.libero_spatial.cameras import LiberoCameras
from inspo_bench.tasks.libero_spatial.libero import spatial_tasks
from inspo_bench.tasks.libero_spatial.sim import LiberoSim

AWAY = np.array([0.0, 0.0, -1.0])


def seconds(fn: object) -> float:
    tic = time.perf_counter()
    fn()  # type: ignore[operator]
    return time.perf_counter() - tic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="0,4,9")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--frames", type=int, default=20)
    args = parser.parse_args()
    tasks = spatial_tasks()
    print(f"{'task':>4} {'build s':>8} {'reset s':>8} {'step ms':>8} {'steps/s':>8} {'observe ms':>11}")
    for index in (int(v) for v in args.tasks.split(",")):
        built: list[LiberoSim] = []
        build = seconds(lambda: built.append(LiberoSim(tasks[index], 0.05, False)))  # noqa: B023
        sim = built[0]
        reset = seconds(lambda: sim.reset(0, AWAY))  # noqa: B023
        rng = np.random.default_rng(0)
        steps = [seconds(lambda: sim.step(np.r_[rng.uniform(-0.3, 0.3, 6), -1.0]))  # noqa: B023
                 for _ in range(args.steps)]
        cameras = LiberoCameras(tasks[index], 0.05, False)
        cameras.observe(sim.get_state(), AWAY)  # the renderer is made on first use
        frames = [seconds(lambda: cameras.observe(sim.get_state(), AWAY)) for _ in range(args.frames)]  # noqa: B023
        step = statistics.median(steps)
        print(f"{index:>4} {build:>8.1f} {reset:>8.2f} {1e3 * step:>8.1f} {1 / step:>8.1f} "
              f"{1e3 * statistics.median(frames):>11.1f}")


if __name__ == "__main__":
    main()
