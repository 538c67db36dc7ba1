"""The paper's cost J, shared by every steerer that needs one (Eq. J-def).

J(x) = sum_j max(lambda_j c_j(s_t, A), 0) + lambda_reg ((||x||^2 / dim x) - 1)^2, where each c_j is
evaluated on the differentiable rollout of the *full* predicted chunk (hinge summed over every
predicted substep, so the gradient pushes every offending point), and feasibility is decided on the
execution chunk only (the first T_e actions), with the suite's planning margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from inspo_bench.constraints import total_violation
from inspo_bench.steer.base import PlanContext


@dataclass
class ChunkCost:
    constraint: torch.Tensor  # (B,) hinge penalty over the full chunk
    exec_violation: torch.Tensor  # (B,) worst violation over the execution chunk (<= 0: feasible)

    @property
    def feasible(self) -> torch.Tensor:
        return self.exec_violation <= 0


def chunk_cost(ctx: PlanContext, actions: torch.Tensor, weight: float) -> ChunkCost:
    """Constraint part of J for chunks (B, T, A) in world units."""
    if not ctx.constraints:
        zeros = actions.new_zeros(actions.shape[0])
        return ChunkCost(zeros, zeros - 1.0)
    points = ctx.predict(actions)  # (B, T, S, 2)
    violation = total_violation(ctx.constraints, points, margin=ctx.margin)  # (B, T, S)
    constraint = torch.relu(weight * violation).flatten(1).sum(-1)
    exec_violation = violation[:, : ctx.execute].flatten(1).max(-1).values
    return ChunkCost(constraint, exec_violation)


def noise_regularizer(x: torch.Tensor) -> torch.Tensor:
    """((||x||^2 / dim x) - 1)^2 per particle: keeps the noise on the Gaussian annulus."""
    dim = x[0].numel()
    return (x.flatten(1).pow(2).sum(-1) / dim - 1.0) ** 2
