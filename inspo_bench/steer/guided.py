"""Gradient-guided diffusion: at every denoising step, eps' = eps + w sqrt(1 - abar_t) grad_x c(x0_hat).

The cost c is the constraint part of J evaluated on the predicted clean chunk x0_hat (Tweedie's
estimate from the current sample), through the differentiable rollout; the gradient flows through the
noise-prediction network. NFE 100 uses DDPM, fewer steps use DDIM (the policy's `--nfe`).
"""

from __future__ import annotations

import math
from typing import Any

import torch

from inspo_bench.errors import UserError
from inspo_bench.steer.base import Plan, PlanContext
from inspo_bench.steer.cost import chunk_cost
from inspo_bench.steer.params import non_negative


class GuidedSteerer:
    name = "guided"
    default_policy = "diffusion"

    def __init__(self, w: float = 30.0, lambda_c: float = 0.05) -> None:
        self.w = non_negative("w", w)
        self.lambda_c = non_negative("lambda-c", lambda_c, strictly=True)

    def params(self) -> dict[str, Any]:
        return {"w": self.w, "lambda_c": self.lambda_c}

    def reset(self) -> None:
        pass

    def plan(self, ctx: PlanContext) -> Plan:
        policy = ctx.policy
        if not hasattr(policy, "schedule"):
            raise UserError(f"--steerer guided needs a diffusion policy, got '{policy.name}'")
        schedule = policy.schedule

        def guidance(x: torch.Tensor, eps: torch.Tensor, t: int) -> torch.Tensor:
            a = float(schedule.abar[t])
            x0 = schedule.predict_x0(x, eps, t)  # Tweedie's clean-chunk estimate, clipped
            cost = chunk_cost(ctx, policy.to_world(x0), self.lambda_c).constraint.sum()
            if not cost.requires_grad or float(cost.detach()) == 0.0:  # nothing to push away from
                return eps.detach()
            (grad,) = torch.autograd.grad(cost, x)
            return (eps + self.w * math.sqrt(1 - a) * torch.nan_to_num(grad)).detach()

        noise = torch.randn((1, *policy.noise_shape), generator=ctx.generator)
        actions = policy.sample(ctx.obs[None], noise, guidance=guidance).detach()
        cost = chunk_cost(ctx, actions, self.lambda_c)
        return Plan(actions[0].numpy(), {"feasible": bool(cost.feasible[0]), "cost": float(cost.constraint[0]),
                                         "nfe": policy.nfe})
