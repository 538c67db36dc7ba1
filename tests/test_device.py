"""--device: the names it takes, what a CPU run keeps (its identity, its arithmetic), and, where torch sees a
CUDA device, that every steerer plans there what it plans on the CPU."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from inspo_bench.core.device import place_policy, resolve_device
from inspo_bench.core.errors import UserError
from inspo_bench.core.steerer import Plan
from inspo_bench.engine.worker import Recipe, Worker
from inspo_bench.policies.normalize import MinMax
from inspo_bench.store.scenestore import frozen_scenes

CUDA = torch.cuda.is_available()
STEERERS = ("none", "best_of_n", "inspo", "projection", "guided")


def test_device_names_are_checked_in_one_line() -> None:
    assert resolve_device("cpu") == torch.device("cpu")
    for bad in ("tpu", "gpu0", "cuda:x"):
        with pytest.raises(UserError, match="--device must be cpu, cuda or cuda:N"):
            resolve_device(bad)
    with pytest.raises(UserError, match=r"only|sees no CUDA device"):
        resolve_device(f"cuda:{torch.cuda.device_count() if CUDA else 0}")
    with pytest.raises(UserError, match=r"has no \.to"):
        place_policy(object(), torch.device("meta"))


@pytest.mark.skipif(CUDA, reason="the message for a machine without CUDA")
@pytest.mark.parametrize("command", [("run", "--suite", "smoke", "--policy", "doubles:toy_policy"),
                                     ("bench", "--suite", "smoke"), ("train", "--task", "pusht")])
def test_cuda_without_a_cuda_device_is_one_line_exit_2(cli, isolated: Path, command: tuple[str, ...]) -> None:
    code, _, err = cli(*command, "--device", "cuda")
    assert code == 2 and "sees no CUDA device" in err and len(err.strip().splitlines()) == 1, err


def test_a_runs_table_label_says_how_it_ran() -> None:
    from inspo_bench.store.identity import variant_label

    assert variant_label({"nominal": False}) == ""
    assert variant_label({"fast": True}) == " --fast"
    assert variant_label({"fast": True, "device": "cuda"}) == " --fast --device cuda"


def test_a_normalizer_moves_with_its_span_as_it_is() -> None:
    data = torch.tensor([[0.1, 5.0], [0.3, 5.0], [0.7, 5.0]])  # the second dimension constant
    norm = MinMax.fit(data)
    moved = norm.to(torch.device("cpu"))
    assert torch.equal(moved.span, norm.span) and torch.equal(moved.low, norm.low)
    assert torch.equal(moved.normalize(data), norm.normalize(data))


def test_device_cpu_is_the_default_run(cli, isolated: Path) -> None:
    common = ("run", "--suite", "smoke", "--steerer", "none", "--scenes", "1")
    assert cli(*common)[0] == 0
    code, text, err = cli(*common, "--device", "cpu")
    assert code == 0 and "0 episodes played, 1 already done" in text, err


class _Enough(Exception):
    """Two planning calls are enough: the episode stops there (and counts as failed)."""


class _Keep:
    def __init__(self) -> None:
        self.plans: list[np.ndarray] = []

    def planned(self, ctx: object, plan: Plan) -> None:
        self.plans.append(plan.actions)

    def stepped(self, env_step: int, outcome: object) -> None:
        if len(self.plans) >= 2:
            raise _Enough


def _first_plans(device: str, steerer: str) -> np.ndarray:
    worker = Worker(Recipe("pusht", steerer, device=device))
    keep = _Keep()
    worker.play(frozen_scenes(worker.suite, 1)[0][0], keep)
    return np.stack(keep.plans[:2])


@pytest.mark.skipif(not CUDA, reason="needs a CUDA device")
@pytest.mark.parametrize("steerer", STEERERS)
def test_every_steerer_plans_on_cuda_what_it_plans_on_the_cpu(steerer: str) -> None:
    cpu, cuda = _first_plans("cpu", steerer), _first_plans("cuda", steerer)
    assert cpu.shape == cuda.shape
    np.testing.assert_allclose(cuda, cpu, atol=0.5)  # Push-T pixels; other kernels, other last digits


@pytest.mark.skipif(not CUDA, reason="needs a CUDA device")
def test_a_cuda_run_is_a_run_of_its_own(cli, isolated: Path) -> None:
    common = ("run", "--suite", "smoke", "--steerer", "inspo", "--np", "8", "--scenes", "1")
    assert cli(*common)[0] == 0
    code, text, err = cli(*common, "--device", "cuda")
    assert code == 0 and "1 episodes played, 0 already done" in text, err
    code, table, _ = cli("table", "--suite", "smoke", "--format", "markdown")
    assert code == 0 and "INSPO --device cuda" in table
