"""Noise-space cross-entropy method: INSPO's population and cost, without its gradient.

Per control step: `iters` batched forward passes at most. Each draws N_p noises from a Gaussian (the
first from N(0, I), its first N_p/2 the previous call's lowest-cost samples when `warm_start = half`),
evaluates INSPO's cost J on them (the same hinge, regularizer and feasibility test, `feasible_on` and
`terminal` as INSPO's), stops once some sample is feasible, and otherwise refits the Gaussian's mean and
per-dimension spread to the `elites` lowest-J samples (the spread floored at `min_std`, so it never
collapses onto one point). The feasible sample of lowest J runs; with none, INSPO's fallbacks (the verified
backups first, with `fallback = verified`).

It answers "does INSPO's gradient matter?" at a matched budget: a CEM iteration is one batched forward
pass, an INSPO iteration a forward and a backward pass. Give `--iters` the mean number of iterations an INSPO
run used (`inspo-bench show RUN` prints it: "iterations per control step") to match their forward passes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.steer.config import ConfiguredSteerer, SteererConfig, param
from inspo_bench.steer.cost import ChunkCost, lambda_c_param, lambda_reg_param, require_finite
from inspo_bench.steer.inspo import (
    PARTICLE,
    VERIFIED,
    WARM_STARTS,
    InspoSteerer,
    evade_param,
    fallback_param,
    feasible_on_param,
    terminal_param,
)
from inspo_bench.steer.params import choice, non_negative, positive_int

positive = partial(non_negative, strictly=True)


@dataclass(frozen=True)
class CemConfig(SteererConfig):
    np: int = param(32, "CEM samples per iteration N_p.", partial(positive_int, minimum=2), column="N_p")
    iters: int = param(4, "CEM iterations (batched forward passes) per planning call, at most.", positive_int,
                       column="iters")
    elites: int = param(8, "CEM elites the Gaussian is refitted to.", positive_int)
    min_std: float = param(0.05, "CEM floor on the refitted spread (per noise dimension).", positive)
    lambda_reg: float = lambda_reg_param()
    lambda_c: float = lambda_c_param()
    fallback: str = fallback_param()
    feasible_on: str = feasible_on_param()
    warm_start: str = param("half", "CEM warm start: half (the N_p/2 lowest-cost samples open the next call) "
                                    "or none.", partial(choice, options=WARM_STARTS))
    evade: str = evade_param()
    terminal: str = terminal_param()

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.elites > self.np:
            raise UserError(f"--elites ({self.elites}) must not exceed --np ({self.np})")


class CemSteerer(ConfiguredSteerer):
    name = "cem"
    population = "np"
    label = "CEM"
    order = 5
    Config = CemConfig

    def __init__(self, **params: Any) -> None:
        self.config = self.Config.build(self.name, params)
        c = self.config
        # INSPO's own cost, feasibility test, terminal check and verified backups, on this config's settings
        self.judge = InspoSteerer(np=c.np, lambda_reg=c.lambda_reg, lambda_c=c.lambda_c, fallback=c.fallback,
                                  feasible_on=c.feasible_on, evade=c.evade, terminal=c.terminal)
        self.reset()

    def reset(self) -> None:
        self.warm: torch.Tensor | None = None
        self.judge.reset()

    @torch.no_grad()
    def plan(self, ctx: PlanContext) -> Plan:
        c, judge = self.config, self.judge
        mean, std = torch.zeros(()), torch.ones(())
        nonfinite, tails = 0, None
        for iteration in range(1, c.iters + 1):
            x = self._draw(ctx, mean, std, first=iteration == 1)
            actions, cost, total = judge.evaluate(ctx, x)
            nonfinite = max(nonfinite, int((~cost.finite).sum()))
            feasible = judge.violation(cost) <= 0
            if c.terminal != "none" and bool(feasible.any()):
                feasible, tails = judge.terminal_check(ctx, actions, feasible)
            if bool(feasible.any()) or iteration == c.iters:
                break
            mean, std = self._refit(x, total)
        chosen = self._choose(x, cost, total, feasible)
        if c.warm_start == "half":
            self.warm = x[torch.argsort(torch.nan_to_num(total, nan=torch.inf))[: c.np // 2]].clone()
        info = {"iterations": iteration, "passes": iteration, "feasible": bool(feasible[chosen]),
                "n_feasible": int(feasible.sum()), "cost": float(total[chosen]), "nonfinite": nonfinite,
                "backup": PARTICLE}
        chunk = actions[chosen]
        if not bool(feasible.any()):
            chunk, info["backup"] = judge.backup(ctx, chunk)
            info["feasible"] = info["backup"] in VERIFIED
        judge.keep_for_next_call(chunk, tails, feasible, chosen)
        return Plan(chunk.cpu().numpy(), info)

    def _draw(self, ctx: PlanContext, mean: torch.Tensor, std: torch.Tensor, first: bool) -> torch.Tensor:
        """N_p samples of the current Gaussian from the episode's noise stream; the first iteration opens with
        the previous call's best half."""
        carried = self.warm if first and self.warm is not None else None
        fresh = ctx.noise(self.config.np - (0 if carried is None else len(carried)))
        x = mean.to(fresh) + std.to(fresh) * fresh
        return x if carried is None else torch.cat([carried, x])

    def _refit(self, x: torch.Tensor, total: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        elite = x[torch.argsort(torch.nan_to_num(total, nan=torch.inf))[: self.config.elites]]
        return elite.mean(0), elite.std(0, unbiased=False).clamp(min=self.config.min_std)

    def _choose(self, x: torch.Tensor, cost: ChunkCost, total: torch.Tensor, feasible: torch.Tensor) -> int:
        """The feasible sample of lowest J; with none, INSPO's fallback particle (never a non-finite chunk)."""
        require_finite(cost)
        if bool(feasible.any()):
            return int(torch.where(feasible, torch.nan_to_num(total, nan=torch.inf), torch.inf).argmin())
        return self.judge.select(x, x, cost, total, feasible)
