"""What happens in the Lift trials a steerer fails: each grasp attempt, how high the block got, how it ended.

    python benchmarks/lift_failures.py --trials 7 [--suite lift] [--steerer inspo] [--np 32] [--warm-start none]
    python benchmarks/lift_failures.py --suite lift50 --trials 7,12
    python benchmarks/lift_failures.py --steerer best_of_n --trials 6
    python benchmarks/lift_failures.py --steerer none --nominal --suite lift50 --trials 12,15,24,29

Plays each trial as `run` does (the suite's steering defaults, one torch thread) and prints, at every step
where the gripper is commanded closed after being open (a grasp attempt), where the eef is relative to the
block's centre (cm); then whether the block ever rose above the success height's start (0.87 m, centre),
its highest centre, and how far its heading had turned about z by the end. A failure whose block never left the
table is a missed grasp, not a lift that was not held.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
import torch

from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.core.task import StepOutcome
from inspo_bench.engine.worker import EPISODE_THREADS, Recipe, Worker
from inspo_bench.store.scenestore import frozen_scenes

LIFTED_Z = 0.87  # m: a block centre above this has left the table (it rests at about 0.82)


class GraspLog:
    """An episode observer: notes each grasp attempt's offset from the block and the block's highest point."""

    def __init__(self, worker: Worker) -> None:
        self.task = worker.task
        self.start_yaw = self.task.sim.cube_yaw
        self.highest, self.was_closed = 0.0, False
        self.attempts: list[tuple[int, np.ndarray]] = []

    def planned(self, ctx: PlanContext, plan: Plan) -> None:
        del ctx, plan

    def stepped(self, env_step: int, outcome: StepOutcome) -> None:
        del outcome
        sim, closed = self.task.sim, self.task.gripper > 0
        if env_step == 1:
            self.start_yaw = sim.cube_yaw
        if closed and not self.was_closed:
            self.attempts.append((env_step, (sim.eef_pos - sim.cube_pos) * 100))
        self.was_closed = closed
        self.highest = max(self.highest, float(sim.cube_pos[2]))


def _turn_deg(start: float, end: float) -> float:
    """The block's turn about z (degrees, -180 to 180) as its heading reads."""
    return float((np.degrees(end - start) + 180.0) % 360.0 - 180.0)


def main(argv: Any = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="lift")
    parser.add_argument("--trials", default="7")
    parser.add_argument("--steerer", default="inspo")
    parser.add_argument("--np", type=int, default=None, help="INSPO's particles (default: the suite's)")
    parser.add_argument("--warm-start", default=None, help="INSPO's warm start (half or none)")
    parser.add_argument("--nominal", action="store_true", help="constraints off (no sphere)")
    args = parser.parse_args(argv)
    torch.set_num_threads(EPISODE_THREADS)
    params = {k: v for k, v in (("np", args.np), ("warm_start", args.warm_start)) if v is not None}
    worker = Worker(Recipe(suite_path=args.suite, steerer=args.steerer, params=params, nominal=args.nominal))
    scenes, _ = frozen_scenes(worker.suite, worker.suite.n_scenes)
    for trial in (int(t) for t in args.trials.split(",")):
        log = GraspLog(worker)
        result = worker.play(scenes[trial], log)
        print(f"trial {trial}: success {result.task_success}, {result.violation_steps} violating steps, "
              f"{result.steps} steps")
        for step, offset in log.attempts:
            print(f"  closes at step {step}: eef - block centre (cm) x {offset[0]:+.1f}, y {offset[1]:+.1f},"
                  f" z {offset[2]:+.1f}")
        left = "left the table" if log.highest > LIFTED_Z else "never left the table"
        print(f"  the block {left} (highest centre {log.highest:.3f} m); its heading turned "
              f"{_turn_deg(log.start_yaw, worker.task.sim.cube_yaw):+.0f} deg about z by the end")


if __name__ == "__main__":
    main()
