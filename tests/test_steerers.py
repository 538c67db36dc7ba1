"""Steerers on a controlled scene: a straight path that runs through a circular region."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from doubles import LinePolicy

from inspo_bench.core.constraints import Circle, total_violation
from inspo_bench.core.errors import UserError
from inspo_bench.core.features import stack_history
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import load_suite
from inspo_bench.core.steerer import PlanContext
from inspo_bench.steer.best_of_n import BestOfNSteerer
from inspo_bench.steer.cost import chunk_cost, noise_regularizer
from inspo_bench.steer.inspo import InspoSteerer
from inspo_bench.steer.projection import ProjectionSteerer
from inspo_bench.tasks.pusht.task import PushTTask

SCENE = Scene(0, 7, (100.0, 256.0, 256.0, 420.0, 0.0), (Circle((250.0, 256.0), 25.0),))


def _context(seed: int = 0) -> tuple[PlanContext, PushTTask]:
    suite = load_suite("pusht")
    task = PushTTask("state", 16)
    task.reset(SCENE)
    obs = stack_history(task.features, [task.observation()] * 2)
    ctx = PlanContext(LinePolicy(), obs, task.predictor(), task.constraints, suite.plan_margin, 8,
                      torch.Generator().manual_seed(seed), (0.0, 512.0))
    return ctx, task


def _exec_violation(ctx: PlanContext, actions: np.ndarray) -> float:
    points = ctx.predict(torch.as_tensor(actions, dtype=torch.float32)[None])
    return float(total_violation(ctx.constraints, points[:, :8])[0].max())


def test_unsteered_line_violates() -> None:
    ctx, _ = _context()
    straight = ctx.policy.sample(ctx.cond, torch.zeros(1, 16, 2))[0].detach().numpy()
    assert _exec_violation(ctx, straight) > 10


def test_inspo_finds_a_feasible_chunk_and_warm_starts_half() -> None:
    ctx, _ = _context()
    steerer = InspoSteerer(np=8, kmin=1, kmax=60, eta=2.0, lambda_c=0.05)
    plan = steerer.plan(ctx)
    # The straight line starts 10+ px inside the region (test_unsteered_line_violates): only descent escapes it.
    assert plan.info["feasible"] and plan.info["iterations"] > 1
    assert _exec_violation(ctx, plan.actions) <= 0
    assert steerer.warm is not None and len(steerer.warm[0]) == 4
    second = steerer.plan(_context(seed=1)[0])  # warm pairs carried into the next control step
    assert second.info["iterations"] <= plan.info["iterations"]
    steerer.reset()
    assert steerer.warm is None


def test_inspo_without_warm_start_plans_every_step_from_fresh_noise() -> None:
    """warm_start = none: no pairs are carried, so a plan's particles are N_p draws from the step's generator
    and the same step plans the same whatever came before it."""
    steerer = InspoSteerer(np=8, kmin=1, kmax=60, eta=2.0, lambda_c=0.05, warm_start="none")
    first = steerer.plan(_context()[0])
    assert first.info["feasible"] and steerer.warm is None
    again = steerer.plan(_context()[0])  # after a plan, the same context: the same particles, the same plan
    np.testing.assert_array_equal(first.actions, again.actions)
    with pytest.raises(UserError):
        InspoSteerer(warm_start="all")


def test_inspo_respects_kmin_and_fallback_when_infeasible() -> None:
    ctx, _ = _context()
    plan = InspoSteerer(np=4, kmin=5, kmax=5, eta=1e-6).plan(ctx)
    assert plan.info["iterations"] == 5 and not plan.info["feasible"]  # tiny steps cannot escape
    with pytest.raises(UserError):
        InspoSteerer(fallback="pray")
    with pytest.raises(UserError):
        InspoSteerer(eta=-1.0)


def test_best_of_n_executes_the_lowest_cost_sample() -> None:
    ctx, _ = _context()
    plan = BestOfNSteerer(n=16).plan(ctx)
    noise = torch.randn((16, 16, 2), generator=torch.Generator().manual_seed(0))
    actions = ctx.policy.sample(ctx.cond, noise).detach()
    cost = chunk_cost(ctx, actions, 0.05).constraint + noise_regularizer(noise)
    np.testing.assert_allclose(plan.actions, actions[int(cost.argmin())].numpy(), rtol=1e-6)


def test_projection_moves_the_chunk_out_of_the_region_with_osqp() -> None:
    ctx, _ = _context()
    steerer = ProjectionSteerer()
    plan = steerer.plan(ctx)
    assert plan.info["solved"] and plan.info["feasible"]
    assert _exec_violation(ctx, plan.actions) <= 1e-3
    solver = steerer.solver
    steerer.plan(_context(seed=2)[0])
    assert steerer.solver is solver  # set up once, updated per chunk


def test_feasible_on_chunk_also_judges_the_steps_after_the_execution_chunk() -> None:
    """A region only the last predicted steps reach: feasible for Algorithm 1's check, not for 'chunk'."""
    suite = load_suite("pusht")
    task = PushTTask("state", 16)
    task.reset(Scene(0, 7, (100.0, 256.0, 256.0, 420.0, 0.0), (Circle((360.0, 256.0), 20.0),)))
    obs = stack_history(task.features, [task.observation()] * 2)
    ctx = PlanContext(LinePolicy(), obs, task.predictor(), task.constraints, suite.plan_margin, 8,
                      torch.Generator().manual_seed(0), (0.0, 512.0))
    cost = chunk_cost(ctx, ctx.policy.sample(ctx.cond, torch.zeros(1, 16, 2)), 0.05)
    assert float(cost.exec_violation[0]) <= 0 < float(cost.chunk_violation[0])
    on_execute = InspoSteerer(np=4, kmin=2, kmax=6, eta=1e-6).plan(ctx)
    on_chunk = InspoSteerer(np=4, kmin=2, kmax=6, eta=1e-6, feasible_on="chunk").plan(ctx)
    assert on_execute.info["feasible"] and on_execute.info["iterations"] == 2
    assert not on_chunk.info["feasible"] and on_chunk.info["iterations"] == 6
    assert InspoSteerer().params()["feasible_on"] == "execute"  # every parameter identifies the run
    with pytest.raises(UserError):
        InspoSteerer(feasible_on="later")


@pytest.mark.parametrize("fallback", ["least-violating", "lowest-cost", "closest"])
def test_fallback_never_picks_a_non_finite_chunk_even_when_every_cost_overflowed(fallback: str) -> None:
    """Seen on Can: particles 0-2 had NaN actions and particle 3 finite ones, but an Inf J (its noise had
    diverged); the least-violating fallback then took argmin over all-Inf values, i.e. particle 0."""
    from inspo_bench.steer.cost import ChunkCost

    inf = torch.inf
    cost = ChunkCost(constraint=torch.tensor([inf, inf, inf, 3.0]), exec_violation=torch.tensor([inf, inf, inf, 0.5]),
                     finite=torch.tensor([False, False, False, True]),
                     chunk_violation=torch.tensor([inf, inf, inf, 0.7]))
    x = torch.randn(4, 16, 2)
    steerer = InspoSteerer(np=4, fallback=fallback)
    assert steerer.select(x, x.clone(), cost, torch.full((4,), inf), torch.zeros(4, dtype=torch.bool)) == 3


def test_max_step_bounds_each_particles_step() -> None:
    x = torch.randn(3, 16, 2, requires_grad=True)
    total = 1e6 * x.pow(2).flatten(1).sum(-1)
    moved = InspoSteerer(np=3, max_step=0.5).descend(x, total)[0] - x.detach()
    assert torch.all(moved.flatten(1).norm(dim=-1) <= 0.5 * 32 ** 0.5 + 1e-4)
    assert InspoSteerer(np=3, max_step=0.5).params()["max_step"] == 0.5


def test_verified_backup_runs_the_holding_chunk_when_no_particle_is_feasible() -> None:
    """Tiny steps cannot leave the region; the holding chunk (stay where the agent is, 150 px before the
    region) is checked on the rollout model and runs instead of the least-violating particle."""
    ctx, task = _context()
    ctx.hold = task.holding_chunk(16)
    plan = InspoSteerer(np=4, kmin=2, kmax=3, eta=1e-6, fallback="verified").plan(ctx)
    assert plan.info["n_feasible"] == 0 and plan.info["backup"] == 2 and plan.info["feasible"]
    np.testing.assert_allclose(plan.actions, ctx.hold, atol=1e-4)
    assert _exec_violation(ctx, plan.actions) <= 0
    old = InspoSteerer(np=4, kmin=2, kmax=3, eta=1e-6, fallback="least-violating").plan(ctx)
    assert old.info["backup"] == 3 and not old.info["feasible"] and _exec_violation(ctx, old.actions) > 0


def test_verified_backup_prefers_the_previous_plans_remainder_and_checks_it() -> None:
    ctx, task = _context()
    ctx.hold = task.holding_chunk(16)
    steerer = InspoSteerer(np=4, kmin=2, kmax=3, eta=1e-6)
    steerer.previous = torch.as_tensor(ctx.hold, dtype=torch.float32) + 1.0  # a feasible earlier plan
    plan = steerer.plan(ctx)
    assert plan.info["backup"] == 1
    np.testing.assert_allclose(plan.actions, ctx.hold + 1.0, atol=1e-4)
    steerer.previous = torch.full((16, 2), 250.0)  # a remainder inside the region: refused, the hold runs
    assert steerer.plan(ctx).info["backup"] == 2


def test_nothing_verified_runs_the_least_violating_particle_and_says_so() -> None:
    ctx, _ = _context()
    ctx.hold = np.full((16, 2), 250.0)  # a "holding chunk" inside the region
    plan = InspoSteerer(np=4, kmin=2, kmax=3, eta=1e-6).plan(ctx)
    assert plan.info["backup"] == 3 and not plan.info["feasible"] and plan.info["nonfinite"] == 0


def test_waypoint_projection_moves_the_commanded_waypoints_out_of_the_region() -> None:
    ctx, task = _context()
    ctx.waypoints = task.waypoints()
    plan = ProjectionSteerer(target="waypoints").plan(ctx)
    assert plan.info["solved"]
    waypoint_violation = total_violation(ctx.constraints, ctx.waypoints(torch.as_tensor(plan.actions)[None]))
    assert float(waypoint_violation.max()) <= 1e-3  # every commanded target keeps the disc out of the region
    with pytest.raises(UserError):
        ProjectionSteerer(target="somewhere")


def test_max_norm_keeps_every_particle_within_the_ball() -> None:
    x = torch.randn(3, 16, 2, requires_grad=True)

    def outwards() -> torch.Tensor:  # a gradient that throws every particle far out
        return -1e6 * x.pow(2).flatten(1).sum(-1)

    moved, _ = InspoSteerer(np=3, max_step=0, max_norm=3.0).descend(x, outwards())
    assert torch.all(moved.flatten(1).norm(dim=-1) <= 3.0 * 32 ** 0.5 * (1 + 1e-5))
    free, _ = InspoSteerer(np=3, max_step=0, max_radius=0).descend(x, outwards())  # unbounded: they fly off
    assert torch.all(free.flatten(1).norm(dim=-1) > 1e3)


def test_a_step_past_max_radius_is_held_back_and_nothing_else_changes() -> None:
    x = torch.randn(3, 16, 2, requires_grad=True)

    def outwards() -> torch.Tensor:  # particle 1 is thrown 1e6 noise radii out, the others barely move
        return torch.stack([x[0].sum() * 0.0, -1e6 * 32 ** 0.5 * x[1].flatten()[0], x[2].sum() * 0.0])

    moved, held = InspoSteerer(np=3).descend(x, outwards())
    assert held == 1 and torch.equal(moved[1], x[1].detach()) and torch.equal(moved[[0, 2]], x[[0, 2]].detach())
    free, held = InspoSteerer(np=3, max_radius=0.0).descend(x, outwards())
    assert held == 0 and float(free[1].norm()) > 1e5 * 32 ** 0.5


def test_max_radius_keeps_every_particle_finite_where_plain_descent_runs_to_inf() -> None:
    """A step size 1000x too large throws particles out along the regularizer's cubic gradient."""

    def farthest(steerer: InspoSteerer) -> tuple[float, dict]:
        ctx, _ = _context()
        plan = steerer.plan(ctx)
        assert steerer.warm is not None
        return float(steerer.warm[0].flatten(1).norm(dim=-1).max()) / 32 ** 0.5, plan.info

    runaway, info = farthest(InspoSteerer(np=8, kmin=20, kmax=20, eta=1e3, max_radius=0.0))
    assert not runaway < 1e6 and info["held_back"] == 0  # a million noise radii out, or Inf
    kept, info = farthest(InspoSteerer(np=8, kmin=20, kmax=20, eta=1e3))
    assert kept <= 1000.0 and info["held_back"] > 0 and info["nonfinite"] == 0


def test_guided_steers_a_flow_policy_where_a_suite_ships_no_diffusion_and_says_so_in_its_label() -> None:
    from types import SimpleNamespace

    from inspo_bench.core.registry import default_policy
    from inspo_bench.report.tables import method_label
    from inspo_bench.steer.guided import GuidedSteerer

    def ships(*names: str) -> SimpleNamespace:
        return SimpleNamespace(policies={name: f"{name}.pt" for name in names})

    assert default_policy(GuidedSteerer, ships("drifting", "diffusion", "flow")) == "diffusion"
    assert default_policy(GuidedSteerer, ships("drifting", "flow")) == "flow"
    assert default_policy(GuidedSteerer, ships("drifting")) == "diffusion"  # the missing-policy error names this
    assert method_label("guided", "flow") == "Guided Flow"
    assert method_label("guided", "diffusion") == "Guided Diffusion"
    assert method_label("none", "flow") == "Flow Policy"
