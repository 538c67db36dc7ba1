"""How INSPO evaluates an iterate: eager autograd, or (`--fast`) inductor graphs over policy and cost together.

Eager, an iteration runs the policy and the cost in grad mode, checks the chunks, and asks autograd for
the noise gradient only if INSPO steps. Compiled, J's value, the chunks and the noise gradient come from
one graph (`torch.func.grad_and_value` over the policy, the rollout and the constraints), so the small
tensors of the cost, its backward and autograd's bookkeeping between them run inside the graph too. That
graph cannot stop half way, so an iterate that may end the loop (iteration >= K_min) is first checked by
a graph without gradients, and the joint graph runs only where INSPO steps. Same arithmetic up to float
rounding (kernels fuse and reorder): a `--fast` run is a run of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import torch

from inspo_bench.core.steerer import PlanContext
from inspo_bench.steer.cost import ChunkCost

Evaluate = Callable[[PlanContext, torch.Tensor], tuple[torch.Tensor, ChunkCost, torch.Tensor]]
Outputs = tuple[torch.Tensor, ...]  # actions, then ChunkCost's fields in order, then J per particle


@dataclass
class Iterate:
    """One iterate's chunks, cost and J per particle; `gradient()` computes dJ/dx only when INSPO steps."""

    actions: torch.Tensor
    cost: ChunkCost
    total: torch.Tensor
    gradient: Callable[[], torch.Tensor]


def finite_sum(total: torch.Tensor) -> torch.Tensor:
    """Sum of J over the particles whose J is finite: what the gradient descends (a non-finite particle's
    J contributes nothing, so it never poisons the others' gradients)."""
    return total.where(torch.isfinite(total), 0.0).sum()


class EagerPasses:
    """The policy and the cost in grad mode, autograd's gradient on demand."""

    def __init__(self, evaluate: Evaluate) -> None:
        self.evaluate = evaluate

    def __call__(self, ctx: PlanContext, x: torch.Tensor, check: bool, last: bool) -> Iterate:
        with torch.set_grad_enabled(not last):  # the last iteration never steps
            x.requires_grad_(not last)
            actions, cost, total = self.evaluate(ctx, x)
        return Iterate(actions, cost, total, lambda: self.noise_gradient(x, total))

    @staticmethod
    def noise_gradient(x: torch.Tensor, total: torch.Tensor) -> torch.Tensor:
        return torch.autograd.grad(finite_sum(total), x)[0]


class CompiledPasses:
    """The joint graph (value, chunks, noise gradient) and the check graph (value and chunks), compiled by
    inductor for INSPO's particle count once per process. The constraints' geometry reaches the graphs as
    tensors (constraints.py), so a new scene is new inputs, not a new graph."""

    def __init__(self, evaluate: Evaluate, options: dict[str, Any] | None = None, backend: Any = "inductor") -> None:
        def objective(x: torch.Tensor, ctx: PlanContext) -> tuple[torch.Tensor, Outputs]:
            actions, cost, total = evaluate(ctx, x)
            outputs = (actions, cost.constraint, cost.exec_violation, cost.finite, cost.chunk_violation, total)
            return finite_sum(total), outputs

        compile_ = partial(torch.compile, dynamic=False, backend=backend, options=options)
        self.joint = compile_(torch.func.grad_and_value(objective, has_aux=True))
        self.value = compile_(objective)

    def __call__(self, ctx: PlanContext, x: torch.Tensor, check: bool, last: bool) -> Iterate:
        ctx.cond  # noqa: B018 (encode the observation before, not inside, the graphs)
        x = x.detach()
        if check or last:
            with torch.no_grad():
                _, outputs = self.value(x, ctx)
            return _iterate(outputs, lambda: self.joint(x, ctx)[0])
        gradient, (_, outputs) = self.joint(x, ctx)
        return _iterate(outputs, lambda: gradient)


def _iterate(outputs: Outputs, gradient: Callable[[], torch.Tensor]) -> Iterate:
    actions, constraint, exec_violation, finite, chunk_violation, total = outputs
    return Iterate(actions, ChunkCost(constraint, exec_violation, finite, chunk_violation), total, gradient)
