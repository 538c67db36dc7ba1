"""Why a policy's LIBERO-Spatial trials fail: each trial played again as `inspo-bench run` plays it, and
sorted by what became of the bowl.

    python benchmarks/libero_failures.py [--suite libero_spatial_state] [--steerer none] [--nominal]
        [--param np=8 ...] [--trials 0,5,17] [--workers 2]

Outcomes: success; never lifted (the fingers closed beside or over the bowl, or never closed); still held at
the step limit (carried, or stalled with it in hand); set down off the plate (the distance from the plate's
centre says whether it was let go on the way or just short); on the plate without the task's success (the
goal test wants the centres within 3 cm). Prints one line per trial and the counts. Needs the [libero] extra.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from typing import Any

import numpy as np
import torch

from inspo_bench.core.parallel import imap_unordered
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import load_suite
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.core.task import StepOutcome
from inspo_bench.engine.worker import EPISODE_THREADS, Recipe, Worker
from inspo_bench.store.scenestore import frozen_scenes
from inspo_bench.tasks.libero_spatial.expert import LIFTED
from inspo_bench.tasks.libero_spatial.sim import BOWL, PLATE

ON_PLATE = 0.06  # m: a bowl set down this near the plate's centre (in xy) rests on it

_WORKER: Worker | None = None


class BowlTracker:
    """An episode observer noting the bowl's height above its start (read at the first plan, before any
    action) and where it ends."""

    def __init__(self, task: Any) -> None:
        self.task, self.start_z, self.highest = task, None, 0.0

    def planned(self, ctx: PlanContext, plan: Plan) -> None:
        if self.start_z is None:
            self.start_z = float(self.task.sim.pos(BOWL)[2])

    def stepped(self, env_step: int, outcome: StepOutcome) -> None:
        assert self.start_z is not None  # a plan comes before every step
        self.highest = max(self.highest, float(self.task.sim.pos(BOWL)[2]) - self.start_z)

    def outcome(self, success: bool) -> tuple[str, float]:
        """The trial's outcome and the bowl's final distance (m, in xy) from the plate's centre."""
        bowl, plate = self.task.sim.pos(BOWL), self.task.sim.pos(PLATE)
        off = float(np.linalg.norm(bowl[:2] - plate[:2]))
        if success:
            return "success", off
        if self.highest < LIFTED:
            return "never lifted", off
        if self.start_z is not None and bowl[2] - self.start_z >= LIFTED:
            return "still held at the limit", off
        return ("on the plate, goal test unmet" if off < ON_PLATE else "set down off the plate"), off


def _init(recipe: Recipe) -> None:
    global _WORKER
    torch.set_num_threads(EPISODE_THREADS)
    _WORKER = Worker(recipe)


def _play(scene: Scene) -> dict[str, Any]:
    assert _WORKER is not None
    tracker = BowlTracker(_WORKER.task)
    result = _WORKER.play(scene, tracker)
    outcome, off = tracker.outcome(result.task_success)
    return {"trial": scene.index, "task": int(scene.init_state[0]), "outcome": outcome, "steps": result.steps,
            "violating_steps": result.violation_steps, "off_plate_cm": round(100 * off, 1),
            "lifted_cm": round(100 * tracker.highest, 1), "error": result.error}


def _param(text: str) -> tuple[str, Any]:
    key, _, value = text.partition("=")
    return key.replace("-", "_"), json.loads(value) if value[:1].isdigit() or value[:1] == "-" else value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="libero_spatial_state")
    parser.add_argument("--steerer", default="none")
    parser.add_argument("--nominal", action="store_true", help="constraints off")
    parser.add_argument("--param", action="append", default=[], help="a steerer parameter, e.g. np=8")
    parser.add_argument("--trials", default="", help="comma list of trial indices (default: all)")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    recipe = Recipe(f"suites/{args.suite}.toml", args.steerer, dict(map(_param, args.param)), nominal=args.nominal)
    scenes, _ = frozen_scenes(load_suite(recipe.suite_path), None)
    wanted = {int(i) for i in args.trials.split(",") if i.strip()} or {s.index for s in scenes}
    rows = []
    for row in imap_unordered(_play, [s for s in scenes if s.index in wanted], args.workers, _init, (recipe,)):
        rows.append(row)
        print(f"trial {row['trial']:2d} task {row['task']}: {row['outcome']}, {row['steps']} steps, lifted "
              f"{row['lifted_cm']} cm, ends {row['off_plate_cm']} cm from the plate's centre, violating steps "
              f"{row['violating_steps']}" + (f", error {row['error'].splitlines()[0]}" if row["error"] else ""),
              flush=True)
    counts = Counter(row["outcome"] for row in rows)
    print(f"{args.suite} / {args.steerer}{' nominal' if args.nominal else ''}, {len(rows)} trials: "
          + ", ".join(f"{name} {count}" for name, count in counts.most_common()))


if __name__ == "__main__":
    main()
