"""Best-of-N: N samples in one batch, execute the one with the lowest cost J (the paper uses N = 32)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.steer.config import ConfiguredSteerer, SteererConfig, param
from inspo_bench.steer.cost import chunk_cost, lambda_c_param, lambda_reg_param, noise_regularizer, require_finite
from inspo_bench.steer.params import positive_int


@dataclass(frozen=True)
class BestOfNConfig(SteererConfig):
    n: int = param(32, "Best-of-N samples.", positive_int, column="N")
    lambda_reg: float = lambda_reg_param()
    lambda_c: float = lambda_c_param()


class BestOfNSteerer(ConfiguredSteerer):
    name = "best_of_n"
    population = "n"
    label = "Best-of-N"
    order = 2
    Config = BestOfNConfig

    @torch.no_grad()
    def plan(self, ctx: PlanContext) -> Plan:
        c = self.config
        noise = ctx.noise(c.n)
        actions = ctx.policy.sample(ctx.cond, noise)
        cost = chunk_cost(ctx, actions, c.lambda_c)
        require_finite(cost)
        total = cost.constraint + c.lambda_reg * noise_regularizer(noise)
        best = int(total.argmin())
        return Plan(actions[best].cpu().numpy(), {"feasible": bool(cost.feasible[best]), "cost": float(total[best]),
                                            "n_feasible": int(cost.feasible.sum())})
