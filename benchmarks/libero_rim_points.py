"""From how many of a LIBERO-Spatial task's official initial states each rim point lifts the bowl: the
measurement behind the expert's per-task order of rim points (`expert.RIM_ORDER`, from the first 20).

    python benchmarks/libero_rim_points.py [--tasks 0-9|4,6,9] [--inits 20] [--workers 2]
    python benchmarks/libero_rim_points.py --demos results/demos/libero_spatial_demos.npz

Rehearses the nominal-style grasp at each of the six rim points (side in y x angle) from each initial
state and prints, per task, the count per point and the order it implies: most lifts first, the fixed
order breaking ties. Needs the [libero] extra. With --demos, counts instead where a demonstrations file's
episodes pinched the rim (the grip site against the bowl when the fingers first close): a task whose
episodes split between points teaches a policy to come down between them.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from inspo_bench.store.demos import episode_bounds
from inspo_bench.tasks.libero_spatial.expert import RIM_CANDIDATES, LiberoExpert, Style
from inspo_bench.tasks.libero_spatial.scenes import NO_OBSTACLE, TASKS, shared_world, task_list
from inspo_bench.tasks.libero_spatial.sim import GRIPPER

EEF, BOWL_OBS = slice(0, 3), slice(9, 12)  # the low-dim observation's eef and first bowl positions


def lifts_per_point(task: int, inits: int) -> list[int]:
    """Per rim point, from how many of the task's first `inits` initial states its grasp lifts the bowl."""
    sim = shared_world(task)
    counts = [0] * len(RIM_CANDIDATES)
    for init in range(inits):
        sim.reset(init, NO_OBSTACLE)
        expert = LiberoExpert(Style.nominal(), np.random.default_rng(0))
        for k, (side, angle) in enumerate(RIM_CANDIDATES):
            counts[k] += expert.lifts(sim, side, angle)
    return counts


def pinched_per_point(demos: Path) -> dict[int, list[int]]:
    """Per task, how many of the file's episodes pinched each rim point (the nearest to where they did)."""
    data = np.load(demos)
    obs, action, ends = data["obs"], data["action"], data["episode_ends"]
    counts = {task: [0] * len(RIM_CANDIDATES) for task in range(TASKS)}
    for (start, end), task in zip(episode_bounds(ends), data["task_index"], strict=True):
        grasp = start + int(np.argmax(action[start:end, GRIPPER] > 0.9))
        offset = obs[grasp, EEF] - obs[grasp, BOWL_OBS]
        side, angle = float(np.sign(offset[1])), float(np.arctan2(offset[0], abs(offset[1])))
        nearest = min(range(len(RIM_CANDIDATES)), key=lambda k: (RIM_CANDIDATES[k][0] != side,
                                                                 abs(RIM_CANDIDATES[k][1] - angle)))
        counts[int(task)][nearest] += 1
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=f"0-{TASKS - 1}", help="tasks, e.g. 4 or 4,6,9 or 0-9")
    parser.add_argument("--inits", type=int, default=20, help="the first N official initial states (of 50)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--demos", type=Path, default=None, help="count a demonstrations file's grasps instead")
    args = parser.parse_args()
    tasks = task_list(args.tasks)
    tic = time.perf_counter()
    header = "task  " + "  ".join(f"({s:+.0f}y,{a:+.2f})" for s, a in RIM_CANDIDATES)
    print(header if args.demos else header + "  order", flush=True)
    if args.demos is not None:
        for task, row in pinched_per_point(args.demos).items():
            if task in tasks:
                print(f"{task:4d}  " + "  ".join(f"{c:11d}" for c in row))
        return
    with ProcessPoolExecutor(args.workers) as pool:
        for task, row in zip(tasks, pool.map(lifts_per_point, tasks, [args.inits] * len(tasks)), strict=True):
            order = sorted(range(len(row)), key=lambda k: -row[k])  # stable: ties keep the fixed order
            print(f"{task:4d}  " + "  ".join(f"{c:11d}" for c in row) + f"  {tuple(order)}", flush=True)
    print(f"{len(tasks)} tasks x {args.inits} initial states in {time.perf_counter() - tic:.0f} s")


if __name__ == "__main__":
    main()
