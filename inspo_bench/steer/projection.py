"""Action projection: the closest chunk (plus a small smoothness term) that satisfies the linearized
constraints, solved with OSQP.

    min_a  ||a - a0||^2 + mu ||D a||^2 + rho * sum(s)
    s.t.   v(a_k) + G (a - a_k) - s <= 0     (each constraint at each predicted substep, linearized at a_k)
           low <= a <= high,  s >= 0

v is the same violation function the judge uses (with the planning margin) and G its Jacobian with
respect to the whole chunk through the differentiable rollout, so the projection works for any task's
rollout model. Rows far from any region are switched off (u = +inf). The L1 slack with a large rho
makes the problem always feasible (an exact penalty: zero slack whenever the hard problem is
feasible). The solver is set up once with a fixed sparsity pattern and updated per chunk; it is
re-linearized `relin` times; a solve that does not reach `solved` keeps the previous chunk.

`target` says what the constraints are linearized on: `rollout` (default) the task's rollout model, the
path the robot will actually take; `waypoints` the commanded waypoints themselves, as the paper's
projection does (its projected waypoints are collision-free but may be hard for the controller to
track). The plan's `feasible` is judged on the rollout model either way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any, ClassVar

import numpy as np
import osqp
import scipy.sparse as sp
import torch

from inspo_bench.core.constraints import total_violation
from inspo_bench.core.errors import UserError
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.steer.config import ConfiguredSteerer, SteererConfig, param
from inspo_bench.steer.params import choice, non_negative, positive_int

FAR = 40.0  # rows whose violation is below -FAR (violation units clear of the region) are switched off
SLACK_PENALTY = 1e3
TARGETS = ("rollout", "waypoints")
GOOD = {osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE}


@dataclass(frozen=True)
class ProjectionConfig(SteererConfig):
    smooth: float = param(0.1, "Projection smoothness weight.", non_negative)
    relin: int = param(2, "Projection re-linearizations.", positive_int)
    target: str = param("rollout", "Projection constrains the rollout model's path (rollout) or the commanded "
                        "waypoints (waypoints, as the paper).", partial(choice, options=TARGETS),
                        column="target")


class ProjectionSteerer(ConfiguredSteerer):
    """The solver (and its sparsity pattern) is built on an episode's first constrained step and reused for
    its later steps; each episode starts afresh, since OSQP warm-starts from its last solution and the
    outcome must not depend on which episode a worker played before (version 2)."""

    name = "projection"
    label = "Action Projection"
    order = 3
    version = 2
    Config = ProjectionConfig
    introduced: ClassVar[dict[str, Any]] = {"target": "rollout"}

    def reset(self) -> None:
        self.solver: osqp.OSQP | None = None
        self.shape: tuple[int, int] | None = None

    def plan(self, ctx: PlanContext) -> Plan:
        with torch.no_grad():
            a0 = ctx.policy.sample(ctx.cond, ctx.noise(1))[0].cpu().double()  # the QP is solved on the CPU
        if not ctx.constraints:
            return Plan(a0.numpy(), {"status": "unconstrained"})
        model = ctx.predict if self.config.target == "rollout" else ctx.waypoints
        if model is None:
            raise UserError("--target waypoints: this task has no waypoint model (Task.waypoints)")
        a = a0.clone()
        statuses = []
        for _ in range(self.config.relin):
            v, jac = self._linearize(ctx, model, a)
            solved, status = self._solve(a0, a, v, jac, ctx.bounds)
            statuses.append(status)
            if solved is None:
                break
            a = solved
        with torch.no_grad():
            final = total_violation(ctx.constraints, ctx.predict(a[None].float()), margin=ctx.margin)
        return Plan(a.float().numpy(), {"feasible": bool(final[0, : ctx.execute].max() <= 0),
                                        "solved": all(s in GOOD for s in statuses),
                                        "shift": float((a - a0).norm())})

    @staticmethod
    def _linearize(ctx: PlanContext, model: Callable[[torch.Tensor], torch.Tensor],
                   a: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """Violations (m,) of every constraint at every point `model` predicts, and their Jacobian (m, n), in
        the suite's violation units (so the slack penalty weighs 1 px on Push-T as it weighs 2 mm on Can)."""
        def violations(chunk: torch.Tensor) -> torch.Tensor:
            points = model(chunk[None])[0]
            stacked = torch.stack([c.violation(points, ctx.margin) for c in ctx.constraints]).flatten()
            return stacked / ctx.violation_unit

        v = violations(a).detach()
        jac = torch.autograd.functional.jacobian(violations, a, vectorize=True)
        return v.numpy(), jac.reshape(len(v), -1).numpy()

    def _setup(self, n: int, m: int, action_dim: int) -> None:
        """Fixed pattern: a dense G block beside -I for the slacks, then the box rows, then s >= 0."""
        diff = (sp.eye(n, k=action_dim, format="csc") - sp.eye(n, format="csc"))[: n - action_dim]  # a_{t+1} - a_t
        quad = sp.eye(n) + self.config.smooth * (diff.T @ diff)
        p_mat = sp.block_diag([2.0 * quad, sp.csc_matrix((m, m))], format="csc")
        a_mat = sp.bmat([[sp.csc_matrix(np.ones((m, n))), -sp.eye(m)],
                         [sp.eye(n), None],
                         [None, sp.eye(m)]], format="csc")
        self.solver = osqp.OSQP()
        self.solver.setup(sp.triu(p_mat, format="csc"), np.zeros(n + m), a_mat, -np.inf * np.ones(m + n + m),
                          np.inf * np.ones(m + n + m), verbose=False, eps_abs=1e-4, eps_rel=1e-4, max_iter=4000,
                          polishing=False)
        self.shape = (n, m)

    def _solve(self, a0: torch.Tensor, a_lin: torch.Tensor, v: np.ndarray, jac: np.ndarray,
               bounds: tuple[float, float]) -> tuple[torch.Tensor | None, Any]:
        n, m = jac.shape[1], jac.shape[0]
        if self.shape != (n, m):
            self._setup(n, m, a0.shape[-1])
        flat0, flat_lin = a0.flatten().numpy(), a_lin.flatten().numpy()
        # New values in CSC order: column j holds G[:, j] then the box 1; slack columns are fixed.
        values = np.concatenate([np.concatenate([jac[:, j], [1.0]]) for j in range(n)] +
                                [np.tile([-1.0, 1.0], m)])
        upper_lin = jac @ flat_lin - v
        upper_lin[v < -FAR] = np.inf
        low = np.concatenate([np.full(m, -np.inf), np.full(n, bounds[0]), np.zeros(m)])
        high = np.concatenate([upper_lin, np.full(n, bounds[1]), np.full(m, np.inf)])
        q = np.concatenate([-2.0 * flat0, np.full(m, SLACK_PENALTY)])
        self.solver.update(q=q, l=low, u=high, Ax=values)
        result = self.solver.solve(raise_error=False)  # the status is checked below
        if result.info.status_val not in GOOD or result.x is None or not np.all(np.isfinite(result.x)):
            return None, result.info.status_val
        return torch.as_tensor(result.x[:n]).reshape(a0.shape), result.info.status_val
