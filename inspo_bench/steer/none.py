"""The unsteered policy: one noise sample, one chunk (the paper's Drifting / Diffusion Policy rows)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.steer.config import ConfiguredSteerer, SteererConfig


@dataclass(frozen=True)
class NoConfig(SteererConfig):
    pass


class NoSteerer(ConfiguredSteerer):
    name = "none"
    label = "Policy"  # the table names the policy itself ("Drifting Policy")
    order = 0
    Config = NoConfig

    @torch.no_grad()
    def plan(self, ctx: PlanContext) -> Plan:
        actions = ctx.policy.sample(ctx.cond, ctx.noise(1))[0]
        return Plan(actions.cpu().numpy(), {"nfe": ctx.policy.nfe})
