"""Test doubles: deterministic generative policies for exercising the runner (never benchmark policies)."""

from __future__ import annotations

import torch

from inspo_bench.core.features import Feature, ObsHistory
from inspo_bench.core.policy import PolicySpec
from inspo_bench.core.spec import SuiteSpec

PUSHT_STATE = (Feature("state", "state", (18,)),)


class StatePolicy:
    """Conditions on the last Push-T state vector as it is (no learned encoder)."""

    def encode(self, obs: ObsHistory) -> torch.Tensor:
        return obs["state"][:, -1]


class ToyPolicy(StatePolicy):
    """A deterministic map from noise to a chunk: walk from the agent towards the block, plus noise."""

    name = "toy"
    nfe = 1
    digest = "toy-policy-v1"

    def __init__(self, suite: SuiteSpec, fail_on_x_below: float | None = None) -> None:
        hz = suite.horizons
        self.spec = PolicySpec(PUSHT_STATE, hz.observe, hz.predict, 2)
        self.noise_shape = (hz.predict, 2)
        self.fail_on_x_below = fail_on_x_below

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        cond = cond.expand(len(noise), -1)
        agent = cond[:, :2]
        block = cond[:, 2:].reshape(cond.shape[0], 8, 2).mean(1)
        if self.fail_on_x_below is not None and float(agent[0, 0]) < self.fail_on_x_below:
            raise RuntimeError("toy policy refuses this scene")
        steps = torch.linspace(1.0 / noise.shape[1], 1.0, noise.shape[1])[None, :, None]
        return agent[:, None] + steps * (block - agent)[:, None] * 0.6 + 10.0 * noise


def toy_policy(suite: SuiteSpec) -> ToyPolicy:
    return ToyPolicy(suite)


def failing_policy(suite: SuiteSpec) -> ToyPolicy:
    """Raises on scenes whose agent starts left of x = 250: exercises failed-episode rows."""
    return ToyPolicy(suite, fail_on_x_below=250.0)


class LinePolicy(StatePolicy):
    """Differentiable double: a straight walk to (400, 256) from the agent, bent by the noise."""

    name = "line"
    nfe = 1
    digest = "line-policy-v1"

    def __init__(self, horizon: int = 16) -> None:
        self.spec = PolicySpec(PUSHT_STATE, 2, horizon, 2)
        self.noise_shape = (horizon, 2)

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        agent = cond.expand(len(noise), -1)[:, :2]
        goal = torch.tensor([400.0, 256.0])
        ramp = torch.linspace(1.0 / noise.shape[1], 1.0, noise.shape[1])[None, :, None]
        bend = 25.0 * noise.mean(dim=1, keepdim=True)  # one lateral offset per chunk, smooth in time
        return agent[:, None] + ramp * (goal - agent)[:, None] + torch.sin(ramp * torch.pi) * bend


class NanPolicy(LinePolicy):
    """LinePolicy whose chunk is NaN wherever the noise's first entry is positive (or everywhere)."""

    name = "nan"
    digest = "nan-policy-v1"

    def __init__(self, everywhere: bool = False) -> None:
        super().__init__()
        self.everywhere = everywhere

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        chunk = super().sample(cond, noise)
        broken = torch.ones(len(noise), dtype=torch.bool) if self.everywhere else noise[:, 0, 0] > 0
        return torch.where(broken[:, None, None], torch.full_like(chunk, torch.nan), chunk)


def nan_everywhere_policy(suite: SuiteSpec) -> NanPolicy:
    return NanPolicy(everywhere=True)


class CrashOncePolicy(ToyPolicy):
    """ToyPolicy whose process dies (os._exit) at its first call, once per marker file: a lost worker."""

    name = "crash-once"

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        import os
        from pathlib import Path

        marker = Path(os.environ["INSPO_TEST_CRASH_MARKER"])
        if not marker.exists():
            marker.write_text(str(os.getpid()))
            os._exit(1)
        return super().sample(cond, noise)


def crash_once_policy(suite: SuiteSpec) -> CrashOncePolicy:
    return CrashOncePolicy(suite)


class SlowPolicy(ToyPolicy):
    """ToyPolicy that sleeps at every call: episodes long enough to interrupt mid-flight."""

    name = "slow"
    seconds = 5.0

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        import time

        time.sleep(self.seconds)
        return super().sample(cond, noise)


def slow_policy(suite: SuiteSpec) -> SlowPolicy:
    return SlowPolicy(suite)


class FailingSteerer:
    """A steerer whose every planning call raises: exercises failed episodes coming from the steerer."""

    name = "failing"
    default_policy = "drifting"
    version = 1

    def params(self) -> dict:
        return {}

    def reset(self) -> None:
        pass

    def plan(self, ctx):
        raise RuntimeError("this steerer always fails")
