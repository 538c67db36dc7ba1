"""Which bowl a LIBERO-Spatial policy reaches for when a trial's instruction is swapped for another task's.

    python benchmarks/libero_instruction_swap.py [--suite libero_spatial_state] [--policy drifting] [--tasks 0-9]

From each task's first trial (constraints off, the noise seeded with 0 the same for every instruction), the
policy plays until it first commands the gripper closed (at most `--plans` plans), once under each of the
10 instructions. Prints, per task and instruction, which bowl the grip site is nearer (in xy) when the
fingers are told to close: T the task's target, O the other black bowl, with both distances in cm. A policy
that uses the words reaches for the other bowl where another task's instruction names it. Needs the [libero]
extra.
"""

from __future__ import annotations

import argparse

from inspo_bench.core.spec import load_suite
from inspo_bench.engine.worker import make_policy
from inspo_bench.store.scenestore import frozen_scenes
from inspo_bench.tasks.libero_spatial.libero import spatial_tasks
from inspo_bench.tasks.libero_spatial.reach import reach
from inspo_bench.tasks.libero_spatial.scenes import SEEDS_PER_TASK, TASKS, task_list


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="libero_spatial_state")
    parser.add_argument("--policy", default="drifting")
    parser.add_argument("--tasks", default=f"0-{TASKS - 1}", help="e.g. 0-9 or 0,4,9")
    parser.add_argument("--plans", type=int, default=14, help="plans before giving up on a grasp")
    args = parser.parse_args()
    suite = load_suite(args.suite)
    scenes, _ = frozen_scenes(suite, suite.n_scenes)
    policy = make_policy(args.policy, suite, None)
    task = suite.make_task()
    instructions = [info.instruction for info in spatial_tasks()]
    target = 0
    for t in task_list(args.tasks):
        cells = []
        for j, text in enumerate(instructions):
            to_target, to_other = reach(task, policy, scenes[SEEDS_PER_TASK * t], text, args.plans,
                                        suite.horizons.execute)
            target += to_target < to_other
            cells.append(f"{j}:{'T' if to_target < to_other else 'O'}({100 * to_target:.0f}/{100 * to_other:.0f})")
        print(f"task {t}: " + " ".join(cells), flush=True)
    print(f"the target bowl under {target} of {len(task_list(args.tasks)) * TASKS} instructions")


if __name__ == "__main__":
    main()
