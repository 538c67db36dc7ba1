"""INSPO (Algorithm 1): optimize the one-step policy's input noise with a population of particles.

Per control step: N_p particles (half warm-started from the previous step's lowest-cost
particle/reference pairs, the rest fresh from N(0, I)); batched gradient descent on J through the
frozen policy and the differentiable rollout; at least K_min and at most K_max iterations, stopping once
some particle's execution chunk is feasible; then the feasible particle closest to its reference noise.

One deliberate precision over the pseudo-code: feasibility is checked on the chunk of the current
iterate *before* its gradient step, and the loop stops there, so the chunk that is executed is exactly
the chunk that was checked (Algorithm 1 checks the pre-update chunk but executes the post-update one).

`warm_start = "none"` carries no pairs, so every plan starts from N_p fresh draws (an ablation: where
every particle is feasible, the half carried over keeps one noise running for many control steps, the
unsteered policy a fresh draw at each).

`feasible_on` says which part of the chunk must be feasible: `execute` (Algorithm 1: the T_e executed
actions) or `chunk` (every predicted step), for tasks where a constraint is lost before it shows in the
execution chunk (a moving obstacle closing in, a wrist tilt the policy has already committed to).

`terminal` asks more of a feasible particle (recursive feasibility): with `hold`, its chunk followed by
the task's holding tail (`PlanContext.hold_after`: stop where the chunk ends) must be feasible too; with
`evade`, the chunk followed by the holding tail or by one of the task's evasive chunks. The plan then
carries the tail that made it feasible, so at the next call the previous plan's remainder is a backup
the model has already seen to end safely. A task without tails has nothing to check: `none` then.

When no particle is feasible after K_max iterations, `fallback` decides:
- `verified` (default): a backup chunk checked through the same rollout model and constraints, first
  the unexecuted remainder of the previous plan (padded by holding its last action), then the task's
  holding chunk (`PlanContext.hold`: brake and stay), then, with `evade = on`, the task's evasive chunks
  in the order it proposes them (`PlanContext.evasive`: moving-obstacle tasks, where holding still is
  not safe when the obstacle sweeps into the robot); the first feasible one runs, else the
  least-violating particle;
- `least-violating`: the particle whose execution chunk violates least (ties: lowest J);
- `lowest-cost`: the particle with the lowest J;
- `closest`: the particle closest to its reference noise, as if all were feasible.
Each plan's info says which ran (`backup`: 0 a feasible particle, 1 the previous plan, 2 the holding
chunk, 3 the fallback particle with nothing feasible, 4 an evasive chunk), how many particles went
non-finite, how many particle steps `max_radius` held back and how many feasible particles the terminal
check turned down (`terminal_rejected`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any, ClassVar

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.steer.config import ConfiguredSteerer, SteererConfig, param
from inspo_bench.steer.cost import (
    ChunkCost,
    chunk_cost,
    lambda_c_param,
    lambda_reg_param,
    noise_regularizer,
    require_finite,
)
from inspo_bench.steer.params import choice, non_negative, positive_int
from inspo_bench.steer.passes import CompiledPasses, EagerPasses

FALLBACKS = ("verified", "least-violating", "lowest-cost", "closest")
PARTICLE, PREVIOUS, HOLD, UNVERIFIED, EVADE = 0, 1, 2, 3, 4  # what a plan executes (info["backup"])
VERIFIED = (PREVIOUS, HOLD, EVADE)
FEASIBLE_ON = ("execute", "chunk")
TERMINALS = ("none", "hold", "evade")
SWITCH = ("on", "off")
WARM_STARTS = ("half", "none")
positive = partial(non_negative, strictly=True)


# How a sample is judged and what runs when none passes: INSPO's settings, which CEM (cem.py) shares.
def fallback_param() -> Any:
    return param("verified", "When nothing is feasible: " + " | ".join(FALLBACKS) + ".",
                 partial(choice, options=FALLBACKS))


def feasible_on_param() -> Any:
    return param("execute", "Feasibility on the executed actions or the whole chunk.",
                 partial(choice, options=FEASIBLE_ON))


def evade_param() -> Any:
    return param("on", "The last verified backup: the task's evasive chunks (moving obstacles): on | off.",
                 partial(choice, options=SWITCH))


def terminal_param() -> Any:
    return param("none", "A sample counts as feasible only if its chunk followed by holding (hold), or by holding "
                         "or an evasive chunk (evade), is feasible: " + " | ".join(TERMINALS) + ".",
                 partial(choice, options=TERMINALS))


@dataclass(frozen=True)
class InspoConfig(SteererConfig):
    np: int = param(32, "INSPO particles N_p.", partial(positive_int, minimum=2), column="N_p")
    kmin: int = param(2, "INSPO minimum iterations.", positive_int)
    kmax: int = param(20, "INSPO maximum iterations.", positive_int)
    eta: float = param(1.0, "INSPO step size.", positive)
    lambda_reg: float = lambda_reg_param()
    lambda_c: float = lambda_c_param()
    fallback: str = fallback_param()
    feasible_on: str = feasible_on_param()
    warm_start: str = param("half", "INSPO warm start: half (the N_p/2 lowest-cost particle-reference pairs "
                                    "carried to the next plan) or none (every particle fresh).",
                            partial(choice, options=WARM_STARTS))
    max_step: float = param(0.0, "INSPO step cap, in units of the noise radius (0: none).", non_negative)
    max_norm: float = param(0.0, "INSPO keeps every particle within this many noise radii (0: no bound).",
                            non_negative)
    max_radius: float = param(1000.0, "INSPO holds back a particle's step that would take it past this many "
                                      "noise radii (0: no limit).", non_negative)
    evade: str = evade_param()
    terminal: str = terminal_param()

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.kmin > self.kmax:
            raise UserError(f"--kmin ({self.kmin}) must not exceed --kmax ({self.kmax})")


class InspoSteerer(ConfiguredSteerer):
    name = "inspo"
    population = "np"
    label = "INSPO"
    order = 4
    Config = InspoConfig
    fast_version = 2  # --fast compiles its iteration (passes.py), beyond the U-Net
    introduced: ClassVar[dict[str, Any]] = {"feasible_on": "execute", "max_step": 0.0, "max_norm": 0.0,
                                            "max_radius": 0.0, "warm_start": "half", "evade": "off",
                                            "terminal": "none"}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.passes: EagerPasses | CompiledPasses = EagerPasses(self.evaluate)

    def accelerate(self) -> None:
        """--fast: each iteration's policy, cost and noise gradient as compiled graphs (passes.py)."""
        from inspo_bench.core.device import COMPILE_OPTIONS

        self.passes = CompiledPasses(self.evaluate, COMPILE_OPTIONS)

    def reset(self) -> None:
        self.warm: tuple[torch.Tensor, torch.Tensor] | None = None
        self.previous: torch.Tensor | None = None  # the last plan's chunk, for the verified backup

    def _initial(self, ctx: PlanContext) -> tuple[torch.Tensor, torch.Tensor]:
        """(particles, references): warm pairs first, then fresh Gaussian samples (x = x_ref)."""
        n_warm = 0 if self.warm is None else len(self.warm[0])
        fresh = ctx.noise(self.config.np - n_warm)
        if self.warm is None:
            return fresh.clone(), fresh
        return torch.cat([self.warm[0], fresh]), torch.cat([self.warm[1], fresh])

    def evaluate(self, ctx: PlanContext, x: torch.Tensor) -> tuple[torch.Tensor, ChunkCost, torch.Tensor]:
        """One batched forward pass: chunks, their constraint cost and J for every particle."""
        actions = ctx.policy.sample(ctx.cond, x)
        cost = chunk_cost(ctx, actions, self.config.lambda_c)
        return actions, cost, cost.constraint + self.config.lambda_reg * noise_regularizer(x)

    def descend(self, x: torch.Tensor, total: torch.Tensor) -> tuple[torch.Tensor, int]:
        """One gradient step on J (evaluated at x in grad mode) for all particles at once (`step`)."""
        return self.step(x, EagerPasses.noise_gradient(x, total))

    def gradient_pass(self, ctx: PlanContext, noise: torch.Tensor) -> None:
        """One iteration's batched forward and backward pass and step from `noise` (left unchanged): what
        each of an iteration's k - 1 non-final passes costs, for the latency bench's limit."""
        x = noise.clone().requires_grad_(True)
        self.descend(x, self.evaluate(ctx, x)[2])

    @torch.no_grad()
    def forward_pass(self, ctx: PlanContext, noise: torch.Tensor) -> None:
        """One batched forward pass (chunks, cost, J) without gradients: the pass that finds a feasible chunk."""
        self.evaluate(ctx, noise)

    def step(self, x: torch.Tensor, grad: torch.Tensor) -> tuple[torch.Tensor, int]:
        """The particles moved against J's gradient; returns them and how many were held.

        The regularizer's gradient is radial and cubic in ||x||: its step is alpha * x with
        alpha = eta * lambda_reg * 4 (r - 1) / dim x, r = ||x||^2 / dim x. Once alpha > 2 (Push-T's
        defaults: past 1.6 noise radii, where a hinge sometimes throws a particle) each step sends the
        particle through the origin to a larger radius, r growing as r^3, and within a few iterations
        its noise, and then its chunk, is Inf. Such far-out particles still explore (the policy sees
        mostly their direction, and their sign flips each step), and bounding them measurably costs
        feasible particles, so the plain step is kept and only a step that would take a particle past
        `max_radius` noise radii (or to NaN/Inf) is held back: that particle stays where it is, so every
        evaluated particle is finite and the policy never sees noise beyond the limit. Nothing else
        changes where no particle gets that far. A NaN/Inf gradient entry moves nothing. Two optional
        bounds: `max_step` > 0 caps a particle's step at max_step * sqrt(dim x); `max_norm` > 0 pulls a
        particle that left the ball of max_norm * sqrt(dim x) back onto it."""
        c = self.config
        x = x.detach()
        step = c.eta * torch.nan_to_num(grad, nan=0.0, posinf=0.0, neginf=0.0)
        radius = x[0].numel() ** 0.5  # the Gaussian shell's radius, sqrt(dim x)
        if c.max_step > 0:
            step = step * _shrink(step, c.max_step * radius)
        moved = x - step
        if c.max_norm > 0:  # back onto the ball
            moved = moved * _shrink(moved, c.max_norm * radius)
        if c.max_radius <= 0:
            return moved, 0
        held = ~(moved.flatten(1).norm(dim=-1) <= c.max_radius * radius)  # NaN/Inf: held too
        return torch.where(held.view(-1, *[1] * (x.dim() - 1)), x, moved), int(held.sum())

    def plan(self, ctx: PlanContext) -> Plan:
        c = self.config
        x, ref = self._initial(ctx)
        nonfinite = held_back = 0
        rejected = 0
        for iteration in range(1, c.kmax + 1):
            current = self.passes(ctx, x, check=iteration >= c.kmin, last=iteration == c.kmax)
            actions, cost, total = current.actions, current.cost, current.total
            nonfinite = max(nonfinite, int((~cost.finite).sum()))
            feasible, tails = self.violation(cost) <= 0, None
            if iteration >= c.kmin and c.terminal != "none" and bool(feasible.any()):
                chunk_feasible = int(feasible.sum())
                feasible, tails = self.terminal_check(ctx, actions.detach(), feasible)
                rejected += chunk_feasible - int(feasible.sum())
            if (iteration >= c.kmin and bool(feasible.any())) or iteration == c.kmax:
                break
            x, held = self.step(x, current.gradient())
            held_back += held
        with torch.no_grad():
            chosen = self.select(x, ref, cost, total, feasible)
            if c.warm_start == "half":
                keep = torch.argsort(torch.nan_to_num(total, nan=torch.inf))[: c.np // 2]
                self.warm = (x[keep].detach().clone(), ref[keep].clone())
            info = {"iterations": iteration, "feasible": bool(feasible[chosen]), "n_feasible": int(feasible.sum()),
                    "cost": float(total[chosen]), "nonfinite": nonfinite, "held_back": held_back, "backup": PARTICLE}
            if c.terminal != "none":
                info["terminal_rejected"] = rejected
            chunk = actions[chosen].detach()
            if not bool(feasible.any()):
                chunk, info["backup"] = self.backup(ctx, chunk)
                info["feasible"] = info["backup"] in VERIFIED
            self.keep_for_next_call(chunk, tails, feasible, chosen)
            return Plan(chunk.cpu().numpy(), info)

    def keep_for_next_call(self, chunk: torch.Tensor, tails: torch.Tensor | None, feasible: torch.Tensor,
                           chosen: int) -> None:
        """The next call's first backup: this plan, with the tail that made it pass the terminal check."""
        self.previous = chunk if tails is None or not bool(feasible[chosen]) else torch.cat([chunk, tails[chosen]])

    def terminal_check(self, ctx: PlanContext, actions: torch.Tensor, feasible: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(the particles still feasible once each chunk must end where a continuation is feasible too, each
        particle's first feasible continuation (B, T, A)); where the task has no continuation, unchanged."""
        which = feasible.nonzero().squeeze(1)
        chunks = actions[which]
        tails = self._continuations(ctx, chunks)  # (n, M, T, A)
        if tails is None:
            return feasible, None
        n, m = tails.shape[:2]
        joined = torch.cat([chunks[:, None].expand(-1, m, -1, -1), tails], dim=2).flatten(0, 1)
        with torch.no_grad():
            ok = (chunk_cost(ctx, joined, self.config.lambda_c).chunk_violation <= 0).view(n, m)
        kept = feasible.clone()
        kept[which] = ok.any(1)
        chosen = torch.zeros_like(actions)
        chosen[which] = tails[torch.arange(n), ok.to(torch.uint8).argmax(1)]  # the first feasible one
        return kept, chosen

    def _continuations(self, ctx: PlanContext, chunks: torch.Tensor) -> torch.Tensor | None:
        """What may follow each chunk (n, T, A) under `terminal`: (n, M, T, A), holding first; None if nothing."""
        steps = chunks.shape[1]
        tails = [] if ctx.hold_after is None else [ctx.hold_after(chunks, steps)[:, None]]
        if self.config.terminal == "evade" and ctx.evasive is not None and len(ctx.evasive):
            evasive = torch.as_tensor(ctx.evasive, dtype=chunks.dtype, device=chunks.device)
            tails.append(evasive[None].expand(len(chunks), -1, -1, -1))
        return torch.cat(tails, dim=1) if tails else None

    def backup(self, ctx: PlanContext, fallback: torch.Tensor) -> tuple[torch.Tensor, int]:
        """With `verified`: the first feasible of (previous plan's remainder, holding chunk, evasive chunks);
        else `fallback`."""
        if self.config.fallback != "verified":
            return fallback, UNVERIFIED
        candidates: list[tuple[torch.Tensor, int]] = []
        if self.previous is not None:
            rest = self.previous[ctx.execute:] if ctx.execute < len(self.previous) else self.previous[-1:]
            candidates.append((_fit(rest, len(fallback)), PREVIOUS))
        if ctx.hold is not None:
            hold = torch.as_tensor(ctx.hold, dtype=fallback.dtype, device=fallback.device)
            candidates.append((_fit(hold, len(fallback)), HOLD))
        if self.config.evade == "on" and ctx.evasive is not None:
            evasive = torch.as_tensor(ctx.evasive, dtype=fallback.dtype, device=fallback.device)
            candidates += [(_fit(chunk, len(fallback)), EVADE) for chunk in evasive]
        if candidates:
            cost = chunk_cost(ctx, torch.stack([chunk for chunk, _ in candidates]), self.config.lambda_c)
            for (chunk, kind), ok in zip(candidates, (self.violation(cost) <= 0).tolist(), strict=True):
                if ok:
                    return chunk, kind
        return fallback, UNVERIFIED

    def violation(self, cost: ChunkCost) -> torch.Tensor:
        return cost.exec_violation if self.config.feasible_on == "execute" else cost.chunk_violation

    def select(self, x: torch.Tensor, ref: torch.Tensor, cost: ChunkCost, total: torch.Tensor,
                feasible: torch.Tensor) -> int:
        """The feasible particle closest to its reference; else the fallback (never a non-finite chunk)."""
        require_finite(cost)
        distance = torch.where(cost.finite, (x - ref).flatten(1).norm(dim=-1), torch.inf)
        violation = self.violation(cost)
        if bool(feasible.any()):
            return int(torch.where(feasible, distance, torch.inf).argmin())
        if self.config.fallback == "closest":
            return int(distance.argmin())
        # least-violating, and what `verified` executes when no backup is feasible either
        largest = torch.finfo(total.dtype).max  # a candidate whose J overflowed still beats every non-candidate
        ranked = torch.nan_to_num(total, nan=largest, posinf=largest)
        if self.config.fallback == "lowest-cost":
            return int(torch.where(cost.finite, ranked, torch.inf).argmin())
        least = violation <= violation.min() + 1e-9  # never a non-finite chunk: those violate by +inf
        return int(torch.where(least, ranked, torch.inf).argmin())


def _fit(chunk: torch.Tensor, length: int) -> torch.Tensor:
    """The first `length` actions of `chunk`, padded by holding its last action."""
    return torch.cat([chunk[:length], chunk[-1:].expand(max(length - len(chunk), 0), -1)])


def _shrink(v: torch.Tensor, limit: float) -> torch.Tensor:
    """Per particle, the factor (<= 1) that brings ||v|| down to `limit`, shaped to broadcast over v."""
    length = v.flatten(1).norm(dim=-1).clamp(min=1e-12)
    return (limit / length).clamp(max=1.0).view(-1, *[1] * (v.dim() - 1))
