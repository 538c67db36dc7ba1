"""How far the Can demonstrations stretch the arm: the source of `can_image`'s `max_reach` (docs/tasks/can.md).

    python benchmarks/can_reach.py [--dataset inspo_bench/data/can_demos.npz]

Prints, over the demonstrations, the distribution of each episode's largest eef distance from the Panda's
shoulder, and the share of all steps beyond 0.88 and 0.89 m.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from inspo_bench.store.demos import episode_bounds
from inspo_bench.tasks.arm.reach import shoulder_of
from inspo_bench.tasks.arm.rollout import DATA_DIR
from inspo_bench.tasks.can.sim import CanSim


def main(argv: Any = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, default=DATA_DIR / "can_demos.npz")
    args = parser.parse_args(argv)
    with np.load(args.dataset) as data:
        eef, ends = data["obs"][:, 0:3].astype(np.float64), data["episode_ends"]
    distance = np.linalg.norm(eef - shoulder_of(CanSim()), axis=1)
    farthest = np.array([distance[a:b].max() for a, b in episode_bounds(ends)])
    quantiles = np.percentile(farthest, [0, 10, 50, 90, 100])
    print(f"{len(farthest)} episodes; each one's farthest eef from the shoulder (m): min {quantiles[0]:.3f}, "
          f"p10 {quantiles[1]:.3f}, median {quantiles[2]:.3f}, p90 {quantiles[3]:.3f}, max {quantiles[4]:.3f}")
    for reach in (0.88, 0.89):
        print(f"steps beyond {reach} m: {(distance > reach).mean() * 100:.2f}% of {len(distance)}")


if __name__ == "__main__":
    main()
