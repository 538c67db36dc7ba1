"""Paired comparison of two runs on the scenes they share: the same scene, seed and noise stream for both.

Successes (and violations) are compared with McNemar's exact test on the discordant scenes; the mean
paired score difference gets a percentile bootstrap interval over scenes (seeded, so it is reproducible).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from sqlalchemy import select
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from inspo_bench.core.errors import UserError
from inspo_bench.store.db import Episode, Run

BOOTSTRAP_SAMPLES = 10_000


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact p-value: under H0 each discordant scene favours A or B with probability 1/2."""
    n, k = only_a + only_b, min(only_a, only_b)
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def bootstrap_mean_ci(diff: np.ndarray, seed: int = 0, level: float = 0.95) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, len(diff), size=(BOOTSTRAP_SAMPLES, len(diff)))].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    return float(np.quantile(means, alpha)), float(np.quantile(means, 1.0 - alpha))


@dataclass
class Paired:
    """Counts over the shared scenes: both / only A / only B, for a yes-no outcome."""

    both: int
    only_a: int
    only_b: int
    neither: int

    @property
    def p_value(self) -> float:
        return mcnemar_exact(self.only_a, self.only_b)

    @staticmethod
    def of(a: np.ndarray, b: np.ndarray) -> Paired:
        return Paired(int((a & b).sum()), int((a & ~b).sum()), int((~a & b).sum()), int((~a & ~b).sum()))


@dataclass
class Comparison:
    run_a: int
    run_b: int
    scenes: int
    success: Paired
    violated: Paired
    score_a: float
    score_b: float
    diff: float  # mean of score_a - score_b over the shared scenes
    diff_ci: tuple[float, float]


def _episodes(session: Session, run_id: int) -> dict[int, Episode]:
    if session.get(Run, run_id) is None:
        raise UserError(f"no run {run_id} in this database")
    rows = session.scalars(select(Episode).where(Episode.run_id == run_id, Episode.status == "done"))
    return {e.scene_index: e for e in rows}


def compare_runs(engine: Engine, run_a: int, run_b: int) -> Comparison:
    with Session(engine) as session:
        runs = {r: session.get(Run, r) for r in (run_a, run_b)}
        a, b = _episodes(session, run_a), _episodes(session, run_b)
        if runs[run_a].config.get("scenes") != runs[run_b].config.get("scenes"):
            raise UserError(f"runs {run_a} and {run_b} play different scene sets ({runs[run_a].config.get('scenes')} "
                            f"vs {runs[run_b].config.get('scenes')}): nothing to pair")
        shared = sorted(set(a) & set(b))
        if not shared:
            raise UserError(f"runs {run_a} and {run_b} share no finished scene")
        succ_a = np.array([bool(a[i].success) for i in shared])
        succ_b = np.array([bool(b[i].success) for i in shared])
        viol_a = np.array([bool(a[i].violated) for i in shared])
        viol_b = np.array([bool(b[i].violated) for i in shared])
        score_a = np.array([a[i].score for i in shared], dtype=float)
        score_b = np.array([b[i].score for i in shared], dtype=float)
    diff = score_a - score_b
    return Comparison(run_a, run_b, len(shared), Paired.of(succ_a, succ_b), Paired.of(viol_a, viol_b),
                      float(score_a.mean()), float(score_b.mean()), float(diff.mean()), bootstrap_mean_ci(diff))


def comparison_rows(c: Comparison) -> tuple[list[str], list[list[str]]]:
    header = ["outcome", "both", f"only run {c.run_a}", f"only run {c.run_b}", "neither", "McNemar exact p"]
    body = [[name, str(p.both), str(p.only_a), str(p.only_b), str(p.neither), f"{p.p_value:.3g}"]
            for name, p in (("success", c.success), ("violated", c.violated))]
    return header, body


def summary_line(c: Comparison) -> str:
    lo, hi = c.diff_ci
    return (f"{c.scenes} shared scenes: score {c.score_a:.1f} (run {c.run_a}) vs {c.score_b:.1f} (run {c.run_b}); "
            f"paired difference {c.diff:+.1f}, bootstrap 95% CI [{lo:+.1f}, {hi:+.1f}]")
