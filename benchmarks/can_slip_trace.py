"""How a carried can breaks the upright limit between plans judged feasible: a step-by-step trace.

    python benchmarks/can_slip_trace.py --scene-seed 102 --trials 1,10 [--suite can] [--np 32]

Plays each trial with INSPO (the suite's steering defaults, one torch thread, as `run` does) and prints the
steps around the first violation: the can's true tilt beside the tilt the executed plan predicted for that
step, whether the can is carried, the eef and the can's offset from it (a slip in the grasp shows as a
moving offset). Then, for every trial, the largest horizontal eef acceleration while carried before the
first violation (mm/step^2), the number that tells whether an acceleration limit could separate violating
from clean trials (docs/experiments/2026-12-24-zero-violations.md).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from inspo_bench.core.spec import load_suite
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.core.task import StepOutcome
from inspo_bench.engine.worker import Recipe, Worker, episode_threads
from inspo_bench.store.scenestore import suite_scenes


class Trace:
    """An episode observer: each step's true features (eef, can, tilt) beside the executed plan's prediction."""

    def __init__(self, worker: Worker) -> None:
        self.task = worker.task
        self.predicted: np.ndarray = np.zeros((0, 7))
        self.k = 0
        self.rows: list[tuple[int, np.ndarray, float, bool, bool]] = []

    def planned(self, ctx: PlanContext, plan: Plan) -> None:
        with torch.no_grad():
            self.predicted = ctx.predict(torch.as_tensor(plan.actions[None], dtype=torch.float32))[0, :, 0].numpy()
        self.k = 0

    def stepped(self, env_step: int, outcome: StepOutcome) -> None:
        predicted = float(self.predicted[self.k, 6]) if self.k < len(self.predicted) else float("nan")
        self.rows.append((env_step, outcome.features[0], predicted, self.task.carried(), outcome.violated))
        self.k += 1


def report(trial: int, trace: Trace) -> None:
    first = next((i for i, row in enumerate(trace.rows) if row[4]), None)
    eef = np.array([row[1][:3] for row in trace.rows])
    accel = np.linalg.norm(np.diff(eef[:, :2], n=2, axis=0), axis=1)  # accel[i]: at step i + 1
    end = len(trace.rows) if first is None else first
    carried = [accel[i - 1] for i in range(1, min(end, len(trace.rows) - 1)) if trace.rows[i][3]]
    print(f"trial {trial}: first violating step {None if first is None else trace.rows[first][0]}, largest "
          f"horizontal eef acceleration while carried before it {1000 * max(carried, default=0.0):.1f} mm/step^2")
    if first is None:
        return
    print(" step  tilt true / planned [deg]  carried  eef [m]                can - eef [m]")
    for step, features, predicted, carried_now, violated in trace.rows[max(first - 10, 0):first + 6]:
        eef_now, can = features[:3], features[3:6]
        mark = "  VIOLATED" if violated else ""
        print(f" {step:4d}  {np.degrees(features[6]):5.1f} / {np.degrees(predicted):5.1f}{mark:10}"
              f"  {carried_now!s:5}  {np.round(eef_now, 3)}  {np.round(can - eef_now, 3)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="can")
    parser.add_argument("--scene-seed", type=int, default=None, help="a generated scene set (default: frozen)")
    parser.add_argument("--trials", default="0")
    parser.add_argument("--np", type=int, default=32)
    args = parser.parse_args()
    suite = load_suite(args.suite)
    trials = [int(t) for t in args.trials.split(",")]
    scenes, _ = suite_scenes(suite, max(trials) + 1, args.scene_seed)
    worker = Worker(Recipe(str(suite.path), "inspo", {"np": args.np}))
    with episode_threads():
        for trial in trials:
            trace = Trace(worker)
            worker.play(scenes[trial], observer=trace)
            report(trial, trace)


if __name__ == "__main__":
    main()
