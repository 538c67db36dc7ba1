"""INSPO's compiled passes (`--fast`): the eager iterate's chunks, cost, J and noise gradient, from graphs
that a new scene feeds new inputs rather than recompiles."""

from __future__ import annotations

from typing import Any

import torch

from inspo_bench.core.features import stack_history
from inspo_bench.core.spec import load_suite
from inspo_bench.core.steerer import PlanContext
from inspo_bench.engine.worker import make_policy
from inspo_bench.steer.inspo import InspoSteerer
from inspo_bench.steer.passes import CompiledPasses, EagerPasses
from inspo_bench.store.scenestore import frozen_scenes


def _contexts(n: int) -> list[PlanContext]:
    """The reset states of the first n frozen Push-T scenes (circles and rectangles both among them)."""
    suite = load_suite("pusht")
    policy, task = make_policy("drifting", suite, None), suite.make_task()
    contexts = []
    for scene in frozen_scenes(suite, n)[0]:
        task.reset(scene)
        obs = stack_history(task.features, [task.observation()] * suite.horizons.observe)
        contexts.append(PlanContext(policy, obs, task.predictor(), list(task.constraints), suite.plan_margin,
                                    suite.horizons.execute, torch.Generator().manual_seed(scene.seed),
                                    violation_unit=suite.violation_unit))
    assert {type(c.region).__name__ for ctx in contexts for c in ctx.constraints} == {"Circle", "Rect"}
    return contexts


def test_the_compiled_passes_give_the_eager_iterate_and_compile_once_for_every_scene() -> None:
    graphs: list[Any] = []

    def counting(graph: torch.fx.GraphModule, _: Any) -> Any:  # runs each captured graph as it is
        graphs.append(graph)
        return graph.forward

    steerer = InspoSteerer(np=6)
    eager, compiled = EagerPasses(steerer.evaluate), CompiledPasses(steerer.evaluate, backend=counting)
    for ctx in _contexts(4):
        x = ctx.noise(6) * 1.5  # off the shell, so the regularizer's gradient is not zero
        for check in (False, True):
            ours, theirs = compiled(ctx, x, check=check, last=False), eager(ctx, x.clone(), check=check, last=False)
            torch.testing.assert_close(ours.actions, theirs.actions.detach())
            torch.testing.assert_close(ours.total, theirs.total.detach())
            for field in ("constraint", "exec_violation", "chunk_violation", "finite"):
                torch.testing.assert_close(getattr(ours.cost, field), getattr(theirs.cost, field).detach())
            torch.testing.assert_close(ours.gradient(), theirs.gradient(), rtol=1e-4, atol=1e-5)
    assert len(graphs) == 2  # the joint graph and the check graph, each traced once for all four scenes


def test_inspo_on_the_compiled_passes_plans_what_the_eager_one_does() -> None:
    steerer, reference = InspoSteerer(np=8), InspoSteerer(np=8)
    steerer.passes = CompiledPasses(steerer.evaluate, backend="aot_eager")
    for ours_ctx, their_ctx in zip(_contexts(3), _contexts(3), strict=True):  # the same seeds: the same noise
        for _ in range(2):  # the second plan starts from the first's warm half
            ours, theirs = steerer.plan(ours_ctx), reference.plan(their_ctx)
            assert ours.info == theirs.info | {"cost": ours.info["cost"]}
            assert abs(ours.info["cost"] - theirs.info["cost"]) <= 1e-4 * max(1.0, abs(theirs.info["cost"]))
            assert abs(ours.actions - theirs.actions).max() < 1e-3  # px


def test_a_fast_worker_runs_inspo_on_the_compiled_passes_as_a_run_of_its_own() -> None:
    from inspo_bench.engine.worker import Recipe, Worker, run_config

    suite = str(load_suite("smoke").path)
    fast, eager = (Worker(Recipe(suite, "inspo", {"np": 4}, fast=flag)) for flag in (True, False))
    assert isinstance(fast.steerer.passes, CompiledPasses) and isinstance(eager.steerer.passes, EagerPasses)
    best_of_n = Worker(Recipe(suite, "best_of_n", {}, fast=True))
    assert not hasattr(best_of_n.steerer, "passes")
    # INSPO's own compiled code plans differently from an older --fast INSPO run: its identity says so; a
    # steerer whose --fast is the compiled U-Net alone keeps the plain mark
    assert run_config(fast, "frozen", None)["fast"] == 2 and "fast" not in run_config(eager, "frozen", None)
    assert run_config(best_of_n, "frozen", None)["fast"] is True
