"""Gradient-guided sampling: at every denoising / integration step the policy's prediction is moved
against grad_x c(x0_hat), the constraint part of J on the predicted clean chunk (Tweedie's estimate),
through the differentiable rollout and the network (for DDPM/DDIM: eps' = eps + w sqrt(1 - abar_t) grad).
Any GuidablePolicy serves it; NFE 100 uses DDPM and fewer steps DDIM for Diffusion Policy (`--nfe`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.policy import GuidablePolicy
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.steer.config import ConfiguredSteerer, SteererConfig, param
from inspo_bench.steer.cost import chunk_cost, lambda_c_param
from inspo_bench.steer.params import non_negative


@dataclass(frozen=True)
class GuidedConfig(SteererConfig):
    w: float = param(30.0, "Guidance strength.", non_negative, column="w")
    lambda_c: float = lambda_c_param()


class CostGuide:
    """The Guide a GuidablePolicy asks at each step: strength w and the gradient of the chunk's cost."""

    def __init__(self, ctx: PlanContext, strength: float, lambda_c: float) -> None:
        self.ctx, self.strength, self.lambda_c = ctx, strength, lambda_c

    def gradient(self, x: torch.Tensor, clean: torch.Tensor) -> torch.Tensor | None:
        cost = chunk_cost(self.ctx, clean, self.lambda_c).constraint.sum()
        if not cost.requires_grad or float(cost.detach()) == 0.0:  # nothing to push away from
            return None
        (grad,) = torch.autograd.grad(cost, x)
        return torch.nan_to_num(grad)


class GuidedSteerer(ConfiguredSteerer):
    name = "guided"
    label = "Guided {policy}"
    order = 1
    default_policy = "diffusion"
    alternative_policies = ("flow",)  # where a suite ships no diffusion policy (LIBERO-Spatial's flow matching)
    Config = GuidedConfig

    def plan(self, ctx: PlanContext) -> Plan:
        policy = ctx.policy
        if not isinstance(policy, GuidablePolicy):
            raise UserError(f"--steerer guided needs a guidable (multi-step) policy, got '{policy.name}'")
        c = self.config
        actions = policy.sample_guided(ctx.cond, ctx.noise(1), CostGuide(ctx, c.w, c.lambda_c)).detach()
        cost = chunk_cost(ctx, actions, c.lambda_c)
        return Plan(actions[0].cpu().numpy(), {"feasible": bool(cost.feasible[0]), "cost": float(cost.constraint[0]),
                                         "nfe": policy.nfe})
