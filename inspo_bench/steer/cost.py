"""The paper's cost J, shared by every steerer that needs one (Eq. J-def).

J(x) = sum_j max(lambda_j c_j(s_t, A), 0) + lambda_reg ((||x||^2 / dim x) - 1)^2, where each c_j is
evaluated on the differentiable rollout of the *full* predicted chunk (hinge summed over every
predicted substep, so the gradient pushes every offending point), and feasibility is decided on the
execution chunk only (the first T_e actions), with the suite's planning margin.

A chunk with any NaN or Inf action, or whose predicted rollout is not finite, gets infinite cost and
violation (and no gradient), so no steerer can rank it first or call it feasible; the runner refuses to
execute a non-finite chunk in any case.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import torch

from inspo_bench.core.constraints import total_violation
from inspo_bench.core.steerer import PlanContext
from inspo_bench.steer.config import param
from inspo_bench.steer.params import non_negative


def lambda_reg_param() -> Any:
    """J's weight on the noise regularizer, as every steerer that minimizes J declares it."""
    return param(10.0, "Noise regularizer weight.", non_negative)


def lambda_c_param() -> Any:
    """J's hinge weight per violation unit, as every steerer that uses J declares it."""
    return param(0.05, "Hinge weight per violation unit.", partial(non_negative, strictly=True))


class NonFiniteActions(RuntimeError):
    """Every candidate chunk had NaN or Inf actions: nothing safe to execute."""


@dataclass
class ChunkCost:
    constraint: torch.Tensor  # (B,) hinge penalty over the full chunk (inf for a non-finite chunk)
    exec_violation: torch.Tensor  # (B,) worst violation over the execution chunk (<= 0: feasible)
    finite: torch.Tensor  # (B,) every action of the chunk is a finite number
    chunk_violation: torch.Tensor  # (B,) worst violation over the whole predicted chunk

    @property
    def feasible(self) -> torch.Tensor:
        return self.exec_violation <= 0


def chunk_cost(ctx: PlanContext, actions: torch.Tensor, weight: float) -> ChunkCost:
    """Constraint part of J for chunks (B, T, A) in world units."""
    finite = torch.isfinite(actions).flatten(1).all(-1)
    if not ctx.constraints:
        zeros = actions.new_zeros(actions.shape[0])
        constraint, exec_violation, chunk_violation = zeros, zeros - 1.0, zeros - 1.0
    else:
        points = ctx.predict(actions)  # (B, T, S, 2)
        violation = total_violation(ctx.constraints, points, margin=ctx.margin) / ctx.violation_unit  # (B, T, S)
        constraint = torch.relu(weight * violation).flatten(1).sum(-1)
        exec_violation = violation[:, : ctx.execute].flatten(1).max(-1).values
        chunk_violation = violation.flatten(1).max(-1).values
    # Finite but huge actions (noise driven far out) can still give NaN/Inf features: such a chunk is as
    # unusable as a NaN one, so it too gets infinite cost and violation.
    finite = finite & torch.isfinite(constraint) & torch.isfinite(exec_violation) & torch.isfinite(chunk_violation)
    inf = torch.full_like(constraint, torch.inf)
    return ChunkCost(torch.where(finite, constraint, inf), torch.where(finite, exec_violation, inf), finite,
                     torch.where(finite, chunk_violation, inf))


def require_finite(cost: ChunkCost) -> None:
    if not bool(cost.finite.any()):
        raise NonFiniteActions("every candidate chunk has NaN or Inf actions; none is executed")


def noise_regularizer(x: torch.Tensor) -> torch.Tensor:
    """((||x||^2 / dim x) - 1)^2 per particle: keeps the noise on the Gaussian annulus."""
    dim = x[0].numel()
    return (x.flatten(1).pow(2).sum(-1) / dim - 1.0) ** 2
