"""The unsteered policy: one noise sample, one chunk (the paper's Drifting / Diffusion Policy rows)."""

from __future__ import annotations

from typing import Any

import torch

from inspo_bench.steer.base import Plan, PlanContext


class NoSteerer:
    name = "none"
    default_policy = "drifting"

    def params(self) -> dict[str, Any]:
        return {}

    def reset(self) -> None:
        pass

    @torch.no_grad()
    def plan(self, ctx: PlanContext) -> Plan:
        noise = torch.randn((1, *ctx.policy.noise_shape), generator=ctx.generator)
        actions = ctx.policy.sample(ctx.obs[None], noise)[0]
        return Plan(actions.numpy(), {"nfe": ctx.policy.nfe})
