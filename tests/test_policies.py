"""Policies: one protocol, differentiable Drifting, deterministic samplers, weights-only checkpoints."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature
from inspo_bench.core.policy import GenerativePolicy, GuidablePolicy, PolicySpec
from inspo_bench.policies.checkpoint import build_net, load_checkpoint, save_checkpoint
from inspo_bench.policies.diffusion import DiffusionPolicy
from inspo_bench.policies.drifting import DriftingPolicy
from inspo_bench.policies.flow import FlowPolicy
from inspo_bench.policies.normalize import MinMax
from inspo_bench.policies.schedule import Schedule, squaredcos_cap_v2

CONFIG = {"action_dim": 2, "obs_dim": 18, "observe": 2, "predict": 16, "down_dims": [16, 32], "step_embed_dim": 32}
SPEC = PolicySpec((Feature("state", "state", (18,)),), 2, 16, 2)


def _saved(tmp_path: Path, kind: str) -> Path:
    torch.manual_seed(0)
    net = build_net(CONFIG)
    obs_norm = MinMax(torch.zeros(18), torch.full((18,), 512.0))
    act_norm = MinMax(torch.zeros(2), torch.full((2,), 512.0))
    path = tmp_path / f"{kind}.pt"
    save_checkpoint(path, kind, CONFIG, net, obs_norm, act_norm, SPEC.to_dict())
    return path


def test_normalizer_round_trip_and_range() -> None:
    data = torch.rand(100, 3) * torch.tensor([10.0, 500.0, 1.0])
    norm = MinMax.fit(data)
    z = norm.normalize(data)
    assert z.min() >= -1 - 1e-6 and z.max() <= 1 + 1e-6
    assert torch.allclose(norm.unnormalize(z), data, atol=1e-4)


def test_drifting_policy_protocol_and_noise_gradients(tmp_path: Path) -> None:
    policy = DriftingPolicy.load(_saved(tmp_path, "drifting"))
    assert isinstance(policy, GenerativePolicy) and policy.nfe == 1 and len(policy.digest) == 64
    assert policy.spec == SPEC and not isinstance(policy, GuidablePolicy)
    cond = policy.encode({"state": torch.rand(3, 2, 18) * 512})
    noise = torch.randn(3, *policy.noise_shape, requires_grad=True)
    actions = policy.sample(cond, noise)
    assert actions.shape == (3, 15, 2)  # from chunk index T_o - 1 on
    actions.sum().backward()
    assert noise.grad is not None and noise.grad.abs().sum() > 0
    assert all(not p.requires_grad for p in policy.net.parameters())  # frozen


def test_diffusion_samplers_are_deterministic_functions_of_their_noise(tmp_path: Path) -> None:
    path = _saved(tmp_path, "diffusion")
    obs = {"state": torch.rand(2, 2, 18) * 512}
    for nfe in (100, 10):
        policy = DiffusionPolicy.load(path, nfe=nfe)
        assert policy.nfe == nfe and isinstance(policy, GuidablePolicy)
        noise = torch.randn(2, *policy.noise_shape, generator=torch.Generator().manual_seed(3))
        with torch.no_grad():
            cond = policy.encode(obs)
            a, b = policy.sample(cond, noise), policy.sample(cond, noise.clone())
        assert a.shape == (2, 15, 2) and torch.equal(a, b)
        assert (a >= -1e-3).all() and (a <= 512 + 1e-3).all()  # clipped samples stay in the data range
    guided = DiffusionPolicy.load(path, nfe=10)
    recorder = _RecordingGuide()
    unguided = guided.sample(guided.encode(obs), torch.ones(2, 16, 2))
    steered = guided.sample_guided(guided.encode(obs), torch.ones(2, 16, 2), recorder)
    assert recorder.calls == len(Schedule().timesteps(10)) == 10  # asked once per denoising step
    assert recorder.shapes == {(2, 15, 2)}  # the predicted clean chunk, in world units from the current step
    assert not torch.allclose(unguided, steered)  # the gradient moved the samples
    with pytest.raises(UserError):
        DiffusionPolicy.load(path, nfe=7)


def test_flow_matching_integrates_deterministically_and_is_guided_at_every_step(tmp_path: Path) -> None:
    path = _saved(tmp_path, "flow")
    obs = {"state": torch.rand(2, 2, 18) * 512}
    for nfe in (10, 3):
        policy = FlowPolicy.load(path, nfe=nfe)
        assert policy.nfe == nfe and isinstance(policy, GuidablePolicy) and policy.noise_shape == (16, 2)
        noise = torch.randn(2, 16, 2, generator=torch.Generator().manual_seed(3))
        with torch.no_grad():
            cond = policy.encode(obs)
            a, b = policy.sample(cond, noise), policy.sample(cond, noise.clone())
        assert a.shape == (2, 15, 2) and torch.equal(a, b)
        assert (a >= -1e-3).all() and (a <= 512 + 1e-3).all()
    policy = FlowPolicy.load(path)
    assert policy.nfe == 10  # pi0.5's default
    recorder = _RecordingGuide()
    unguided = policy.sample(policy.encode(obs), torch.zeros(2, 16, 2))
    steered = policy.sample_guided(policy.encode(obs), torch.zeros(2, 16, 2), recorder)
    assert recorder.calls == 10 and recorder.shapes == {(2, 15, 2)}
    assert float(steered[..., 0].mean()) > float(unguided[..., 0].mean())  # pushed the way the cost falls
    with pytest.raises(UserError):
        FlowPolicy.load(path, nfe=0)


def test_the_flow_loss_regresses_the_straight_paths_velocity_at_a_uniform_point() -> None:
    target = torch.rand(4, 16, 2) * 2 - 1
    torch.manual_seed(1)
    s, noise = torch.rand(4), torch.randn_like(target)  # what the loss draws, in its order
    seen: dict[str, torch.Tensor] = {}

    class Oracle(torch.nn.Module):
        def forward(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
            seen.update(x=x, t=t)
            return target - noise

    policy = FlowPolicy(Oracle(), MinMax(torch.zeros(18), torch.ones(18)), MinMax(-torch.ones(2), torch.ones(2)),
                        SPEC, "test", CONFIG)
    torch.manual_seed(1)
    assert float(policy.loss(torch.zeros(4, 36), target, None)) == 0.0
    assert torch.allclose(seen["x"], (1 - s)[:, None, None] * noise + s[:, None, None] * target)
    assert torch.allclose(seen["t"], s * 100)


class _RecordingGuide:
    """Pushes every clean action towards +x; records how often and with what it is asked."""

    strength = 5.0

    def __init__(self) -> None:
        self.calls, self.shapes = 0, set()

    def gradient(self, x: torch.Tensor, clean: torch.Tensor) -> torch.Tensor:
        self.calls += 1
        self.shapes.add(tuple(clean.shape))
        (grad,) = torch.autograd.grad(-clean[..., 0].sum(), x)
        return grad


def test_the_unet_takes_a_chunk_its_halvings_do_not_divide_padded_with_its_last_action() -> None:
    from inspo_bench.policies.nets import ConditionalUnet1D

    torch.manual_seed(0)
    net = ConditionalUnet1D(7, 4, (16, 32, 64), step_embed_dim=16).eval()  # two halvings: lengths of 4k pass
    x, t, cond = torch.randn(3, 10, 7), torch.zeros(3), torch.randn(3, 4)
    out = net(x, t, cond)
    assert out.shape == (3, 10, 7)
    padded = torch.cat([x, x[:, -1:].expand(3, 2, 7)], dim=1)  # LIBERO's 10 is run as 12, the last action twice
    assert torch.allclose(out, net(padded, t, cond)[:, :10], atol=1e-6)
    assert net(torch.randn(3, 16, 7), t, cond).shape == (3, 16, 7)


def test_schedule_matches_squaredcos_cap_v2() -> None:
    betas = squaredcos_cap_v2(100)
    assert betas.shape == (100,) and betas[0] < 1e-3 and betas.max() <= 0.999
    abar = Schedule().abar
    assert abar[0] > 0.999 and abar[-1] < 1e-3


def test_corrupt_or_foreign_checkpoints_are_user_errors(tmp_path: Path) -> None:
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint at all")
    with pytest.raises(UserError, match="corrupt"):
        load_checkpoint(junk)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(UserError, match="not an inspo-bench"):
        load_checkpoint(other)
    with pytest.raises(UserError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt")


def test_train_command_writes_checkpoint_and_card(cli, isolated: Path) -> None:
    out = isolated / "tiny_drifting.pt"
    code, text, _ = cli("train", "--policy", "drifting", "--steps", "3", "--batch", "4", "--dims", "16,32",
                        "--eval-every", "0", "--final-episodes", "1", "--out", str(out))
    assert code == 0, text
    data, digest = load_checkpoint(out)
    assert data["kind"] == "drifting" and len(digest) == 64
    card = (isolated / "tiny_drifting.card.json").read_text()
    assert '"steps": 3' in card and "heldout_score" in card and "inspo-bench train" in card


def test_train_without_a_final_evaluation_says_so(cli, isolated: Path) -> None:
    out = isolated / "tiny_drifting.pt"
    common = ("train", "--steps", "1", "--batch", "4", "--dims", "16,32", "--eval-every", "0", "--out", str(out))
    code, text, _ = cli(*common, "--final-episodes", "0")
    assert code == 0 and "no held-out evaluation" in text, text
    assert json.loads(out.with_suffix(".card.json").read_text())["heldout_score"]["mean_task_score"] is None
    code, _, error = cli(*common, "--final-episodes", "-1")
    assert code == 2 and "--final-episodes >= 0" in error


def test_train_init_continues_a_checkpoint_and_refuses_another_architecture(cli, isolated: Path) -> None:
    first, second = isolated / "a_drifting.pt", isolated / "b_drifting.pt"
    common = ("train", "--policy", "drifting", "--batch", "4", "--eval-every", "0", "--final-episodes", "1")
    assert cli(*common, "--steps", "2", "--dims", "16,32", "--out", str(first))[0] == 0
    code, text, _ = cli(*common, "--steps", "0", "--dims", "16,32", "--init", str(first), "--out", str(second))
    assert code == 0, text
    a, b = load_checkpoint(first)[0], load_checkpoint(second)[0]  # no step taken: the same weights
    assert all(torch.equal(a["state_dict"][k], b["state_dict"][k]) for k in a["state_dict"])
    assert a["act_norm"]["low"].equal(b["act_norm"]["low"])
    card = (isolated / "b_drifting.card.json").read_text()
    assert '"init"' in card and load_checkpoint(first)[1] in card
    third = isolated / "c_drifting.pt"  # a continued continuation keeps the whole chain on its card
    assert cli(*common, "--steps", "0", "--dims", "16,32", "--init", str(second), "--out", str(third))[0] == 0
    chain = json.loads((isolated / "c_drifting.card.json").read_text())["init"]
    assert chain["sha256"] == load_checkpoint(second)[1] and chain["init"]["sha256"] == load_checkpoint(first)[1]
    code, _, error = cli(*common, "--steps", "1", "--dims", "16,64", "--init", str(first), "--out", str(second))
    assert code == 2 and "cannot continue" in error


@pytest.mark.parametrize("kind", ["drifting", "diffusion", "flow"])
def test_training_any_kind_writes_a_checkpoint_with_its_spec(cli, tmp_path: Path, kind: str) -> None:
    """The training loop has no branch on the kind: each trains a few steps through its own loss and options."""
    out = tmp_path / f"{kind}.pt"
    code, _, err = cli("train", "--task", "pusht", "--policy", kind, "--steps", "2", "--batch", "4", "--dims", "16,32",
                       "--eval-every", "0", "--final-episodes", "1", "--out", str(out))
    assert code == 0, err
    data, _ = load_checkpoint(out)
    assert data["kind"] == kind and PolicySpec.from_dict(data["spec"]) == PolicySpec(
        (Feature("state", "state", (18,)),), 2, 16, 2)
    card = json.loads(out.with_suffix(".card.json").read_text())
    assert card["steps"] == 2 and card["spec"] == data["spec"]
    drifting_defaults = {"group": 8, "grouping": "timestep", "positives": 1, "scale": "batch",
                         "temperatures": [0.02, 0.05, 0.2]}
    assert (json.loads(json.dumps(card["config"]["options"])) == drifting_defaults) == (kind == "drifting")


def test_drifting_trains_on_pooled_positives_with_per_group_kernels(cli, tmp_path: Path) -> None:
    out = tmp_path / "pooled.pt"
    code, _, err = cli("train", "--task", "pusht", "--steps", "2", "--batch", "4", "--dims", "16,32", "--eval-every",
                       "0", "--final-episodes", "1", "--positives", "3", "--option", "scale=group", "--option",
                       "temperatures=[0.05,1.0]", "--out", str(out))
    assert code == 0, err
    options = json.loads(out.with_suffix(".card.json").read_text())["config"]["options"]
    assert options["positives"] == 3 and options["scale"] == "group" and options["temperatures"] == [0.05, 1.0]
    code, _, err = cli("train", "--task", "pusht", "--steps", "1", "--option", "temperatures=[0]", "--out",
                       str(tmp_path / "bad.pt"))
    assert code == 2 and "temperatures" in err
