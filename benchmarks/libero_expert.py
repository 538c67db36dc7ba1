"""The scripted LIBERO-Spatial expert played through a suite's task, as a policy would be: the same trials,
the same obstacle, the same success and violation tests.

    python benchmarks/libero_expert.py [--suite libero_spatial] [--nominal] [--scenes 50] [--out FILE.json]

The expert's style on a trial is drawn from the trial's seed. Prints one line per trial (task, seed,
success, violating steps, steps) and the totals; `--nominal` turns the constraints off (the sphere still
moves, and overlaps are still counted, as in a nominal run). Needs the [libero] extra.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from inspo_bench.core.spec import load_suite
from inspo_bench.store.scenestore import frozen_scenes
from inspo_bench.tasks.libero_spatial.expert import LiberoExpert, Style


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="libero_spatial")
    parser.add_argument("--nominal", action="store_true", help="constraints off")
    parser.add_argument("--scenes", type=int, default=None, help="the first N trials (default: all)")
    parser.add_argument("--out", type=Path, default=None, help="write the per-trial rows here (JSON)")
    args = parser.parse_args()
    suite = load_suite(args.suite)
    task = suite.make_task()
    scenes, _ = frozen_scenes(suite, args.scenes)
    rows = []
    for scene in scenes:
        tic = time.perf_counter()
        task.reset(scene, constraints_on=not args.nominal)
        rng = np.random.default_rng(scene.seed)
        expert = LiberoExpert(Style.sample(rng), rng)
        success, violations, overlaps, steps = False, 0, 0, 0
        while steps < suite.max_steps and not success:
            outcome = task.step(expert.act(task.sim))
            steps += 1
            success, violations, overlaps = success or outcome.success, violations + outcome.violated, \
                overlaps + outcome.overlap
        rows.append({"scene": scene.index, "task": int(scene.init_state[0]), "seed": int(scene.init_state[2]),
                     "success": success, "violation_steps": violations, "overlap_steps": overlaps, "steps": steps})
        print(f"trial {scene.index:2d} task {rows[-1]['task']} seed {rows[-1]['seed']}: success {success}, "
              f"violating steps {violations}, overlapping {overlaps}, {steps} steps, "
              f"{time.perf_counter() - tic:.1f} s", flush=True)
    n = len(rows)
    print(f"{args.suite}{' nominal' if args.nominal else ''}: success {sum(r['success'] for r in rows)}/{n}, "
          f"violated {sum(r['violation_steps'] > 0 for r in rows)}/{n}, "
          f"overlapped {sum(r['overlap_steps'] > 0 for r in rows)}/{n}")
    if args.out is not None:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
