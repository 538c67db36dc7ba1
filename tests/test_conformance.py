"""Every registered task and shipped policy passes the conformance checks; a task brought in from outside the
package (tests/tiny_task.py, one module and one suite file) runs through every steerer."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest
from libero_gate import needs_libero

from inspo_bench.analysis.conformance import ConformanceError, check_policy, check_task
from inspo_bench.core import registry
from inspo_bench.core.spec import load_suite
from inspo_bench.engine.worker import make_policy
from inspo_bench.store.scenestore import frozen_scenes

TINY = str(Path(__file__).parent / "data" / "tiny.toml")
SUITES = {"pusht": "pusht", "can": "can", "lift": "lift", "libero_spatial": "libero_spatial"}  # one per task
GATED = {"libero_spatial": needs_libero}  # tasks whose simulator comes with an extra


def test_every_registered_task_has_a_suite_here() -> None:
    assert set(SUITES) == set(registry.TASK_PACKAGES)


@pytest.mark.parametrize("suite_name", [*(pytest.param(s, marks=GATED.get(t, ())) for t, s in SUITES.items()), TINY])
def test_task_conforms(suite_name: str) -> None:
    suite = load_suite(suite_name)
    scene = frozen_scenes(suite, 1)[0][0]
    measured = check_task(suite, scene)
    assert measured["rollout_max_error"] <= suite.make_task().rollout_tolerance


@pytest.mark.parametrize("suite_name, policy", [pytest.param(s, p, marks=GATED.get(t, ())) for t, s in SUITES.items()
                                                 for p in load_suite(s).policies])
def test_shipped_policy_conforms(suite_name: str, policy: str) -> None:
    suite = load_suite(suite_name)
    check_policy(make_policy(policy, suite, 10 if policy == "diffusion" else None), suite,
                 frozen_scenes(suite, 1)[0][0])


def test_a_broken_rollout_model_is_caught() -> None:
    import tiny_task

    suite = load_suite(TINY)
    original = tiny_task.SPEED
    tiny_task.SPEED = 0.6  # the simulator moves faster than the model in predictor() assumes
    try:
        task_cls = tiny_task.TinyTask
        predictor = task_cls.predictor

        def slow_model(self):  # the rollout keeps the old speed
            start = self.pos.copy()
            import torch

            return lambda a: (torch.as_tensor(start) + 0.5 * a.clamp(-1, 1).cumsum(-2))[..., None, :]

        task_cls.predictor = slow_model
        with pytest.raises(ConformanceError, match="rollout model off"):
            check_task(suite, frozen_scenes(suite, 1)[0][0])
    finally:
        tiny_task.SPEED = original
        task_cls.predictor = predictor


def test_a_policy_for_another_suite_is_refused(cli) -> None:
    code, _, err = cli("run", "--suite", "can", "--policy", "tiny_task:tiny_policy", "--scenes", "1")
    assert code == 2 and "does not fit suite 'can'" in err and "observation features" in err


@pytest.mark.parametrize("steerer", sorted(registry.STEERERS))
def test_an_outside_task_runs_through_every_steerer(cli, steerer: str) -> None:
    code, out, err = cli("run", "--suite", TINY, "--steerer", steerer, "--policy", "tiny_task:tiny_policy")
    assert code == 0, err
    assert "3 episodes played" in out


def test_steering_the_outside_task_avoids_the_disc_the_policy_runs_into(cli) -> None:
    for steerer in ("none", "inspo"):
        assert cli("run", "--suite", TINY, "--steerer", steerer, "--policy", "tiny_task:tiny_policy")[0] == 0
    code, out, err = cli("table", "--suite", "tiny", "--format", "csv")
    assert code == 0, err
    frame = list(csv.DictReader(io.StringIO(out)))
    cr = {r["steerer"]: float(r["cr"]) for r in frame}
    success = {r["steerer"]: int(r["success"]) for r in frame}
    assert cr["none"] > 0 and cr["inspo"] == 0.0 and success["inspo"] >= success["none"]


def test_an_outside_steerer_runs_with_its_own_parameters_and_table_label(cli) -> None:
    base = ("run", "--suite", TINY, "--steerer", "tiny_task:ScaledNoise", "--policy", "tiny_task:tiny_policy")
    for scale in ("0", "1"):
        code, out, err = cli(*base, "--param", f"scale={scale}")
        assert code == 0 and "3 episodes played" in out, err
    code, _, err = cli(*base, "--param", "scale=-1")
    assert code == 2 and "--scale must be a non-negative" in err
    code, _, err = cli(*base, "--param", "colour=red")
    assert code == 2 and "has no parameter 'colour'" in err
    code, out, _ = cli("table", "--suite", "tiny", "--format", "markdown")
    assert "| Scaled noise | 2 | scale=0 |" in out and "| Scaled noise | 2 | scale=1 |" in out
