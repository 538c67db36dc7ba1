"""The --fast U-Net: the same function and the same noise gradient as the eager network, on every chunk
shape the suites use, and a policy that runs on it plans the same actions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.policies.fast import FastUnet, accelerate
from inspo_bench.policies.nets import ConditionalUnet1D


def _perturbed_net(action_dim: int, cond_dim: int) -> ConditionalUnet1D:
    torch.manual_seed(0)
    net = ConditionalUnet1D(action_dim, cond_dim, (16, 32, 64)).eval().requires_grad_(False)
    for p in net.parameters():  # away from the initial zeros and ones, so every weight matters
        p.add_(0.1 * torch.randn_like(p))
    return net


@pytest.mark.parametrize(("length", "action_dim", "shared"), [(16, 2, True), (10, 7, True), (16, 7, False)])
def test_the_gemm_unet_is_the_eager_function_and_gradient(length: int, action_dim: int, shared: bool) -> None:
    net = _perturbed_net(action_dim, 12)
    fast = FastUnet(net)
    x = torch.randn(6, length, action_dim, requires_grad=True)
    cond = torch.randn(1, 12).expand(6, -1) if shared else torch.randn(6, 12)
    timestep = torch.zeros(6, dtype=torch.long) if shared else torch.arange(6) * 7  # diffusion: one per row
    eager = net(x, timestep, cond)
    (eager_grad,) = torch.autograd.grad(eager.pow(2).sum(), x)
    ours = fast(x, timestep, cond)
    (our_grad,) = torch.autograd.grad(ours.pow(2).sum(), x)
    assert ours.shape == eager.shape
    torch.testing.assert_close(ours, eager, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(our_grad, eager_grad, atol=1e-5, rtol=1e-5)
    assert not any(p.requires_grad for p in fast.parameters())  # frozen: the backward is the noise's alone


def test_a_policy_on_the_gemm_unet_samples_what_the_eager_one_does() -> None:
    from inspo_bench.core.features import stack_history
    from inspo_bench.core.spec import load_suite
    from inspo_bench.engine.worker import make_policy
    from inspo_bench.store.scenestore import frozen_scenes

    suite = load_suite("pusht")
    eager, fast = make_policy("drifting", suite, None), accelerate(make_policy("drifting", suite, None), False)
    assert isinstance(fast.net, FastUnet)
    task = suite.make_task()
    task.reset(frozen_scenes(suite, 1)[0][0])
    cond = eager.encode(stack_history(task.features, [task.observation()] * suite.horizons.observe))
    noise = torch.randn(8, *eager.noise_shape, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        np.testing.assert_allclose(fast.sample(cond, noise).numpy(), eager.sample(cond, noise).numpy(), atol=1e-4)
    with pytest.raises(UserError, match="no ConditionalUnet1D"):
        accelerate(object())


@pytest.mark.slow  # about 4 minutes of inductor compiles
def test_a_fast_run_is_a_run_of_its_own_and_the_table_says_so(cli, isolated: Path) -> None:
    common = ("run", "--suite", "smoke", "--steerer", "none", "--scenes", "1")
    assert cli(*common)[0] == 0
    code, text, err = cli(*common, "--fast")
    assert code == 0 and "1 episodes played, 0 already done" in text, err
    inspo = ("run", "--suite", "smoke", "--steerer", "inspo", "--np", "4", "--scenes", "1", "--fast")
    code, text, err = cli(*inspo)  # its iterations through the compiled joint and check graphs (passes.py)
    assert code == 0 and "1 episodes played" in text, err
    code, table, _ = cli("table", "--suite", "smoke", "--format", "markdown")
    assert code == 0 and "Drifting Policy --fast" in table and table.count("Drifting Policy") == 2
    assert "INSPO --fast" in table
