"""The noise-space cross-entropy method (issue 56): INSPO's cost and backups, a Gaussian refit instead of a
gradient, on the controlled straight-line scene of test_steerers.py."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_steerers import _context, _exec_violation

from inspo_bench.core.errors import UserError
from inspo_bench.steer.cem import CemSteerer


def test_cem_refits_until_a_sample_is_feasible_and_warm_starts_half() -> None:
    ctx, _ = _context()
    steerer = CemSteerer(np=16, iters=12, elites=4, lambda_c=0.05)
    plan = steerer.plan(ctx)
    assert plan.info["feasible"] and plan.info["backup"] == 0
    assert plan.info["passes"] == plan.info["iterations"] >= 1
    assert _exec_violation(ctx, plan.actions) <= 0
    assert steerer.warm is not None and len(steerer.warm) == 8
    steerer.reset()
    assert steerer.warm is None


def test_one_iteration_is_one_batch_of_samples_and_the_best_feasible_runs() -> None:
    """With one iteration CEM is best-of-N_p on INSPO's cost: the feasible sample of lowest J, if any."""
    ctx, _ = _context()
    plan = CemSteerer(np=32, iters=1, elites=4, warm_start="none").plan(ctx)
    assert plan.info["iterations"] == 1
    if not plan.info["n_feasible"]:
        assert plan.info["backup"] != 0, "no feasible sample: INSPO's fallbacks decide"


def test_the_refit_moves_the_gaussian_to_the_elites_and_keeps_a_floor_on_its_spread() -> None:
    steerer = CemSteerer(np=4, elites=2, min_std=0.1)
    x = torch.tensor([[[1.0, 1.0]], [[1.0, 1.0]], [[5.0, 5.0]], [[9.0, 9.0]]])
    mean, std = steerer._refit(x, torch.tensor([0.0, 1.0, 2.0, 3.0]))
    assert torch.equal(mean, torch.ones(1, 2)) and torch.allclose(std, torch.full((1, 2), 0.1))


def test_the_same_context_plans_the_same_without_warm_start() -> None:
    steerer = CemSteerer(np=8, iters=4, elites=2, warm_start="none")
    first = steerer.plan(_context()[0])
    np.testing.assert_array_equal(first.actions, steerer.plan(_context()[0]).actions)


def test_bad_cem_parameters_are_refused() -> None:
    for bad in ({"elites": 40, "np": 32}, {"iters": 0}, {"min_std": 0}, {"np": 1}, {"fallback": "pray"}):
        with pytest.raises(UserError):
            CemSteerer(**bad)
