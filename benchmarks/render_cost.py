"""What image observations cost: per planning call during evaluation, and per training frame.

    python benchmarks/render_cost.py [--suites pusht_image,can_image] [--frames 40]

For each image suite: one observation of the live simulator (what an episode renders; a planning call
needs T_o of them) and one restored demonstration state rendered (what `render-demos` does per frame),
medians in ms over --frames, after a short random walk from the first frozen scene.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from inspo_bench.core.spec import load_suite
from inspo_bench.store.scenestore import frozen_scenes


def ms(fn: object) -> float:
    tic = time.perf_counter()
    fn()  # type: ignore[operator]
    return 1e3 * (time.perf_counter() - tic)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suites", default="pusht_image,can_image")
    parser.add_argument("--frames", type=int, default=40)
    args = parser.parse_args()
    print(f"{'suite':12} {'observe ms':>11} {'per planning call ms':>21} {'training frame ms':>18}")
    for name in args.suites.split(","):
        suite = load_suite(name)
        task = suite.make_task()
        task.reset(frozen_scenes(suite, 1)[0][0])
        rng = np.random.default_rng(0)
        task.observation()  # renderers are made on first use
        live, restored = [], []
        for _ in range(args.frames):
            task.step(task.probe_actions(rng, 1)[0])
            live.append(ms(task.observation))
            state = task.sim.get_state() if hasattr(task.sim, "get_state") else task.sim.state_vector()
            restored.append(ms(lambda s=state, t=task: (t.restore(s), t.observation())))
        observe = statistics.median(live)
        print(f"{name:12} {observe:>11.1f} {observe * suite.horizons.observe:>21.1f} "
              f"{statistics.median(restored):>18.1f}")


if __name__ == "__main__":
    main()
