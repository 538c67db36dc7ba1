"""A task and a policy small enough to read in one sitting, registered the way a user's own would be.

A point robot moves 0.5 per step along its commanded direction (actions clipped to [-1, 1]) from its start
towards a goal at (5, 0); a disc of radius 0.5 sits on the straight line. The policy walks straight at the
goal, bent sideways by its noise; as a two-step sampler it is also a GuidablePolicy. The suite file is
tests/data/tiny.toml (`task = "tiny_task:PACKAGE"`): one package and one suite file, nothing else.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from inspo_bench.core.constraints import Circle, KeepOut, total_violation
from inspo_bench.core.features import Feature, Observation, ObsHistory
from inspo_bench.core.policy import Guide, PolicySpec
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import SuiteSpec
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.core.task import StepOutcome, TaskPackage
from inspo_bench.steer.config import ConfiguredSteerer, SteererConfig, param
from inspo_bench.steer.params import non_negative

GOAL = np.array([5.0, 0.0])
SPEED = 0.5
CLEARANCE = 0.1  # the robot's radius


class TinyTask:
    name = "tiny"
    features = (Feature("state", "state", (2,)),)
    action_dim = 2
    action_low, action_high = -1.0, 1.0
    rollout_tolerance = 1e-5

    def __init__(self, obs: str, horizon: int) -> None:
        self.pos = np.zeros(2)
        self.keep_out: list[KeepOut] = []
        self.constraints_on = True

    def reset(self, scene: Scene, constraints_on: bool = True) -> None:
        self.pos = np.asarray(scene.init_state[:2], dtype=np.float64)
        self.keep_out = [KeepOut(region, CLEARANCE) for region in scene.regions]
        self.constraints_on = constraints_on

    def observation(self) -> Observation:
        return {"state": self.pos.astype(np.float32)}

    @property
    def constraints(self) -> list[KeepOut]:
        return self.keep_out if self.constraints_on else []

    def predictor(self) -> Callable[[torch.Tensor], torch.Tensor]:
        start = torch.as_tensor(self.pos)

        def predict(actions: torch.Tensor) -> torch.Tensor:
            moves = SPEED * actions.clamp(self.action_low, self.action_high)
            return (start.to(actions.dtype) + moves.cumsum(dim=-2))[..., None, :]

        return predict

    def step(self, action: np.ndarray) -> StepOutcome:
        self.pos = self.pos + SPEED * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        point = torch.as_tensor(self.pos)[None]
        overlap = bool((total_violation(self.keep_out, point) > 0).any()) if self.keep_out else False
        success = bool(np.linalg.norm(self.pos - GOAL) < 0.3)
        return StepOutcome(100.0 * success, success, overlap and self.constraints_on, overlap, self.pos[None].copy())

    def probe_actions(self, rng: np.random.Generator, steps: int) -> np.ndarray:
        return rng.uniform(-1.0, 1.0, size=(steps, 2))

    def holding_chunk(self, steps: int) -> np.ndarray:
        return np.zeros((steps, 2))  # no motion


PACKAGE = TaskPackage(name="tiny", task="tiny_task:TinyTask", score_label="SR", length_unit="m",
                      scene_generator="tiny_task:generate_scene")


def generate_scene(scene_seed: int, index: int) -> Scene:
    rng = np.random.default_rng([scene_seed, index])
    start = (0.0, float(rng.uniform(-0.2, 0.2)))
    return Scene(index, 1000 * scene_seed + index, start, (Circle((2.5, float(rng.uniform(-0.1, 0.1))), 0.5),))


class TinyPolicy:
    """Straight at the goal at full speed, bent sideways (out and back) by the mean of the noise."""

    name = "tiny"
    nfe = 2
    digest = "tiny-policy-v1"

    def __init__(self, suite: SuiteSpec) -> None:
        hz = suite.horizons
        self.spec = PolicySpec(TinyTask.features, hz.observe, hz.predict, 2)
        self.noise_shape = (hz.predict - hz.observe + 1, 2)

    def encode(self, obs: ObsHistory) -> torch.Tensor:
        return obs["state"][:, -1]

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        cond = cond.expand(len(noise), -1)
        heading = torch.as_tensor(GOAL, dtype=cond.dtype) - cond
        heading = heading / heading.norm(dim=-1, keepdim=True).clamp(min=1e-6)
        steps = noise.shape[1]
        swing = torch.cos(torch.pi * (torch.arange(steps) + 0.5) / steps)[None, :, None]  # out, then back
        bend = 2.0 * noise.mean(dim=1, keepdim=True)
        return (heading[:, None] + swing * bend).clamp(-1.0, 1.0)

    def sample_guided(self, cond: torch.Tensor, noise: torch.Tensor, guide: Guide) -> torch.Tensor:
        """Two 'denoising' steps, each moving the noise against the guide's gradient."""
        x = noise
        for _ in range(self.nfe):
            with torch.enable_grad():
                x = x.detach().requires_grad_(True)
                grad = guide.gradient(x, self.sample(cond, x))
            if grad is not None:
                x = x - guide.strength * 0.01 * grad
        return self.sample(cond, x.detach())


def tiny_policy(suite: SuiteSpec, nfe: int = 2) -> TinyPolicy:
    return TinyPolicy(suite)


@dataclass(frozen=True)
class ScaledNoiseConfig(SteererConfig):
    scale: float = param(1.0, "How much of the drawn noise to keep.", non_negative, column="scale")


class ScaledNoise(ConfiguredSteerer):
    """A steerer from outside the package (`--steerer tiny_task:ScaledNoise`): one sample of scaled noise."""

    name = "scaled_noise"
    label = "Scaled noise"
    Config = ScaledNoiseConfig

    @torch.no_grad()
    def plan(self, ctx: PlanContext) -> Plan:
        noise = self.config.scale * torch.randn((1, *ctx.policy.noise_shape), generator=ctx.generator)
        return Plan(ctx.policy.sample(ctx.cond, noise)[0].numpy(), {"nfe": ctx.policy.nfe})
