"""An episode is defined by (suite, scene, seed), never by what the worker played before it: each steerer,
with the state it keeps between control steps (warm starts, OSQP's warm-started solver), plays scene 1 the
same fresh as after scene 0. Replays for figures depend on it."""

from __future__ import annotations

import pytest

from inspo_bench.engine.worker import WARM_UP_CALLS, Recipe, Worker
from inspo_bench.store.scenestore import frozen_scenes

CASES = [("none", {}, None), ("best_of_n", {"n": 4}, None), ("projection", {}, None),
         ("inspo", {"np": 4, "kmax": 3}, None), ("guided", {}, 10), ("cem", {"np": 4, "iters": 3, "elites": 2}, None)]


@pytest.mark.parametrize(("steerer", "params", "nfe"), CASES, ids=[c[0] for c in CASES])
def test_an_episode_does_not_depend_on_the_episode_before(steerer: str, params: dict, nfe: int | None) -> None:
    def outcome(worker: Worker, scene) -> tuple:
        result = worker.play(scene)
        assert result.status == "done", result.error
        return result.task_score, result.violation_steps, result.steps, result.extra["plan_info"]

    fresh = Worker(Recipe("smoke", steerer, params, nfe=nfe))
    scenes, _ = frozen_scenes(fresh.suite)
    alone = outcome(fresh, scenes[1])
    seasoned = Worker(Recipe("smoke", steerer, params, nfe=nfe))
    outcome(seasoned, scenes[0])
    assert outcome(seasoned, scenes[1]) == alone


def test_a_cold_worker_warms_up_untimed_once_and_plays_the_same_episodes() -> None:
    """A --fast or accelerator worker first plays a few untimed, unrecorded planning calls (compiling there,
    not inside an episode's planning times); what it then records is what a warm worker records."""
    warm = Worker(Recipe("smoke", "inspo", {"np": 4, "kmax": 3}))
    scenes, _ = frozen_scenes(warm.suite)
    expected = warm.play(scenes[0])
    cold = Worker(Recipe("smoke", "inspo", {"np": 4, "kmax": 3}))
    calls = []
    plan = cold.steerer.plan
    cold.steerer.plan = lambda ctx: calls.append(1) or plan(ctx)
    cold.cold = True
    first = cold.play(scenes[0])
    assert len(calls) == WARM_UP_CALLS + first.control_steps and not cold.cold
    assert (first.task_score, first.violation_steps, first.extra["plan_info"]) == \
        (expected.task_score, expected.violation_steps, expected.extra["plan_info"])
    second = cold.play(scenes[1])  # warmed once per process
    assert len(calls) == WARM_UP_CALLS + first.control_steps + second.control_steps
