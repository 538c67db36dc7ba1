"""Push-T as the runner sees it: reset to a scene, observe, predict, step, judge constraints."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from inspo_bench.constraints import KeepOut, total_violation
from inspo_bench.errors import UserError
from inspo_bench.spec import Scene
from inspo_bench.tasks.base import StepOutcome
from inspo_bench.tasks.pusht import geometry
from inspo_bench.tasks.pusht.rollout import AgentRollout
from inspo_bench.tasks.pusht.sim import PushTSim

OBS_KINDS = ("state", "image")


def keep_out_for(scene: Scene) -> list[KeepOut]:
    return [KeepOut(region, geometry.AGENT_RADIUS) for region in scene.regions]


class PushTTask:
    """gym-pusht with obstacle regions; the agent disc (radius 15) must stay out of every region."""

    name = "pusht"
    action_low, action_high = 0.0, 512.0

    def __init__(self, obs: str, horizon: int) -> None:
        if obs not in OBS_KINDS:
            raise UserError(f"unknown observation kind '{obs}' for pusht (known: {', '.join(OBS_KINDS)})")
        self.obs_kind = obs
        self.sim = PushTSim()
        self.rollout = AgentRollout(horizon)
        self.regions: list[KeepOut] = []
        self.constraints_on = True

    def reset(self, scene: Scene, constraints_on: bool = True) -> None:
        self.sim.reset(scene.init_state)
        self.regions = keep_out_for(scene)
        self.constraints_on = constraints_on

    @property
    def constraints(self) -> list[KeepOut]:
        """The constraints a steerer must respect (none in a nominal run)."""
        return self.regions if self.constraints_on else []

    def observation(self) -> np.ndarray:
        return self.sim.features() if self.obs_kind == "state" else self.sim.pixels()

    def predictor(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """Chunks (B, T, 2) -> predicted substep agent positions (B, T, 10, 2) from the current state."""
        pos = torch.as_tensor(self.sim.agent_pos, dtype=torch.float32)
        vel = torch.as_tensor(self.sim.agent_vel, dtype=torch.float32)
        return lambda actions: self.rollout(pos.to(actions.dtype), vel.to(actions.dtype), actions)

    def step(self, action: np.ndarray) -> StepOutcome:
        target = np.clip(np.asarray(action, dtype=np.float64), self.action_low, self.action_high)
        path = torch.as_tensor(self.sim.step(target))
        overlap = bool((total_violation(self.regions, path) > 0).any()) if self.regions else False
        cover = self.sim.coverage()
        return StepOutcome(
            task_score=100.0 * float(np.clip(cover / geometry.SUCCESS_COVERAGE, 0.0, 1.0)),
            success=cover > geometry.SUCCESS_COVERAGE,
            violated=overlap and self.constraints_on,
            overlap=overlap,
        )
