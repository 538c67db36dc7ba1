"""Where and why a Can run breaks the upright limit: the first violating step of each trial, as the planner saw it.

    python benchmarks/can_tilt_failures.py --trials 7,15,26,29,31,34,45,49 [--suite can_image] [--np 32]
    python benchmarks/can_tilt_failures.py --trials 45 --steps 312-352   (every step of a window)

Plays each trial with INSPO (the suite's steering defaults, --np particles, one torch thread, as `run`
does) and prints, at the first violating step: the eef position and its distance from the arm's shoulder
(Panda link 2; the arm is near full stretch from about 0.9 m), the can's tilt, the can's angle to the
fingers' axis (about 8 degrees in a square grasp), the tilt that the executed plan's rollout predicted
for that step, and the planning call's constraints and backup. With --steps it prints, for every step of
the window, the rotation commanded against the rotation the wrist made. A violation that the rollout
predicted is a planning gap (the constraint was not planned); one that it did not predict is model error.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.core.task import StepOutcome
from inspo_bench.engine.worker import EPISODE_THREADS, Recipe, Worker
from inspo_bench.store.scenestore import frozen_scenes
from inspo_bench.tasks.arm.reach import shoulder_of
from inspo_bench.tasks.arm.rollout import rotation_steps
from inspo_bench.tasks.arm.sim import ROT_SCALE


class FirstViolation:
    """An episode observer: notes what the last plan predicted and reports the first violating step."""

    def __init__(self, worker: Worker, window: tuple[int, int] | None) -> None:
        self.task, self.window = worker.task, window
        self.shoulder = shoulder_of(self.task.sim)
        self.farthest = 0.0  # the eef's largest distance from the shoulder so far, m
        self.predicted_tilt: np.ndarray = np.zeros(0)
        self.plan_note, self.k, self.reported = "", 0, False
        self.last_actions: np.ndarray = np.zeros((0, 7))
        self.quat = np.array([0.0, 0.0, 0.0, 1.0])  # the eef's at the last step (set at every plan)

    def planned(self, ctx: PlanContext, plan: Plan) -> None:
        with torch.no_grad():
            features = ctx.predict(torch.as_tensor(plan.actions[None], dtype=torch.float32))
        self.predicted_tilt = np.degrees(features[0, :, 0, 6].numpy())
        names = ", ".join(type(c).__name__ for c in ctx.constraints)
        self.plan_note = f"constraints [{names}], backup {plan.info.get('backup')}"
        self.k, self.last_actions, self.quat = 0, plan.actions, self.task.sim.eef_quat

    def stepped(self, env_step: int, outcome: StepOutcome) -> None:
        task, k = self.task, self.k
        self.k += 1
        tilt = np.degrees(task.tilt())
        if self.window and self.window[0] <= env_step <= self.window[1]:
            turned = rotation_steps(self.quat, task.sim.eef_quat)
            print(f"  step {env_step}: rotation commanded {np.round(self.last_actions[k, 3:6] * ROT_SCALE, 3)}"
                  f" made {np.round(turned, 3)} rad; tilt {tilt:.1f} (predicted {self.predicted_tilt[k]:.1f})")
        self.quat = task.sim.eef_quat
        self.farthest = max(self.farthest, float(np.linalg.norm(task.sim.eef_pos - self.shoulder)))
        if outcome.violated and not self.reported:
            self.reported = True
            in_fingers = Rotation.from_quat(task.sim.eef_quat).inv().apply(task.sim.can_axis)
            print(f"  first violating step {env_step}: eef {np.round(task.sim.eef_pos, 3)}, "
                  f"{np.linalg.norm(task.sim.eef_pos - self.shoulder):.3f} m from the shoulder; tilt {tilt:.1f} deg, "
                  f"can to fingers {np.degrees(np.arccos(-in_fingers[2])):.1f} deg; the plan predicted "
                  f"{self.predicted_tilt[k]:.1f} deg here ({self.plan_note})")


def main(argv: Any = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="can_image")
    parser.add_argument("--trials", default="7,15,26,29,31,34,45,49")
    parser.add_argument("--np", type=int, default=32)
    parser.add_argument("--steps", default="", help="a window of steps to print, e.g. 312-352")
    args = parser.parse_args(argv)
    torch.set_num_threads(EPISODE_THREADS)
    worker = Worker(Recipe(suite_path=args.suite, steerer="inspo", params={"np": args.np}))
    scenes, _ = frozen_scenes(worker.suite, worker.suite.n_scenes)
    window = tuple(int(s) for s in args.steps.split("-")) if args.steps else None
    for trial in (int(t) for t in args.trials.split(",")):
        print(f"trial {trial}")
        observer = FirstViolation(worker, window)
        result = worker.play(scenes[trial], observer)
        print(f"  success {result.task_success}, {result.violation_steps} violating steps, {result.steps} steps;"
              f" the eef at most {observer.farthest:.3f} m from the shoulder; at the end the eef"
              f" {np.linalg.norm(worker.task.sim.eef_pos - observer.shoulder):.3f} m out, the can at"
              f" {np.round(worker.task.sim.can_pos, 3)}, grasped {worker.task.sim.grasped()}")


if __name__ == "__main__":
    main()
