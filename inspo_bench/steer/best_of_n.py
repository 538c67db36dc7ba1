"""Best-of-N: N samples in one batch, execute the one with the lowest cost J (the paper uses N = 32)."""

from __future__ import annotations

from typing import Any

import torch

from inspo_bench.steer.base import Plan, PlanContext
from inspo_bench.steer.cost import chunk_cost, noise_regularizer, require_finite
from inspo_bench.steer.params import non_negative, positive_int


class BestOfNSteerer:
    name = "best_of_n"
    default_policy = "drifting"

    def __init__(self, n: int = 32, lambda_reg: float = 10.0, lambda_c: float = 0.05) -> None:
        self.n = positive_int("n", n)
        self.lambda_reg = non_negative("lambda-reg", lambda_reg)
        self.lambda_c = non_negative("lambda-c", lambda_c, strictly=True)

    def params(self) -> dict[str, Any]:
        return {"n": self.n, "lambda_reg": self.lambda_reg, "lambda_c": self.lambda_c}

    def reset(self) -> None:
        pass

    @torch.no_grad()
    def plan(self, ctx: PlanContext) -> Plan:
        noise = torch.randn((self.n, *ctx.policy.noise_shape), generator=ctx.generator)
        actions = ctx.policy.sample(ctx.obs[None].expand(self.n, *ctx.obs.shape), noise)
        cost = chunk_cost(ctx, actions, self.lambda_c)
        require_finite(cost)
        total = cost.constraint + self.lambda_reg * noise_regularizer(noise)
        best = int(total.argmin())
        return Plan(actions[best].numpy(), {"feasible": bool(cost.feasible[best]), "cost": float(total[best]),
                                            "n_feasible": int(cost.feasible.sum())})
