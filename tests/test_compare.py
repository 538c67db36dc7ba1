"""Paired comparison of two runs: McNemar's exact test and a bootstrap interval on the score difference."""

from __future__ import annotations

import numpy as np
import pytest

from inspo_bench.report.compare import bootstrap_mean_ci, mcnemar_exact

TOY = "doubles:toy_policy"


def test_mcnemar_exact_values() -> None:
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32)  # all five discordant scenes favour B
    assert mcnemar_exact(9, 1) == pytest.approx(2 * 11 / 1024)
    assert mcnemar_exact(3, 3) == 1.0


def test_bootstrap_interval_covers_the_mean_and_is_reproducible() -> None:
    diff = np.array([0.0, 10.0, 20.0, -5.0, 15.0])
    lo, hi = bootstrap_mean_ci(diff)
    assert lo < diff.mean() < hi and (lo, hi) == bootstrap_mean_ci(diff)
    assert bootstrap_mean_ci(np.full(7, 3.0)) == (3.0, 3.0)


def test_compare_command_pairs_two_runs(cli) -> None:
    assert cli("run", "--suite", "smoke", "--policy", TOY)[0] == 0
    assert cli("run", "--suite", "smoke", "--policy", TOY, "--steerer", "best_of_n", "--n", "4")[0] == 0
    code, out, err = cli("compare", "1", "2")
    assert code == 0, err
    assert "McNemar exact p" in out and "2 shared scenes" in out and "bootstrap 95% CI" in out


def test_compare_refuses_unknown_runs(cli) -> None:
    assert cli("run", "--suite", "smoke", "--policy", TOY)[0] == 0
    code, _, err = cli("compare", "1", "9")
    assert code == 2 and "no run 9" in err


@pytest.mark.slow  # about 2 minutes: generating a scene set means solving its scenes with the expert
def test_compare_refuses_different_scene_sets(cli) -> None:
    assert cli("run", "--suite", "smoke", "--policy", TOY)[0] == 0
    assert cli("run", "--suite", "smoke", "--policy", TOY, "--scene-seed", "3", "--scenes", "1")[0] == 0
    code, _, err = cli("compare", "1", "2")
    assert code == 2 and "different scene sets" in err
