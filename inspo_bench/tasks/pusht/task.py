"""Push-T as the runner sees it: reset to a scene, observe, predict, step, judge constraints."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from inspo_bench.core.constraints import KeepOut, total_violation
from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature, Observation
from inspo_bench.core.scene import Scene
from inspo_bench.core.task import StepOutcome
from inspo_bench.tasks.pusht import geometry, view
from inspo_bench.tasks.pusht.rollout import AgentRollout
from inspo_bench.tasks.pusht.sim import KP, KV, PushTSim

# Diffusion Policy's conventions: the state is agent xy and the T's 8 keypoints; images are 96x96 RGB from
# gym-pusht's own renderer (no obstacle is ever drawn) beside the agent position.
FEATURES = {"state": (Feature("state", "state", (18,)),),
            "image": (Feature("image", "image", (96, 96, 3)), Feature("agent_pos", "state", (2,)))}


def keep_out_for(scene: Scene) -> list[KeepOut]:
    return [KeepOut(region, geometry.AGENT_RADIUS) for region in scene.regions]


class PushTTask:
    """gym-pusht with obstacle regions; the agent disc (radius 15) must stay out of every region."""

    name = "pusht"
    action_dim = 2
    action_low, action_high = 0.0, 512.0
    rollout_tolerance = 1e-3  # px: the rollout re-implements the PD law exactly (float32 round-off only)

    def __init__(self, obs: str, horizon: int) -> None:
        if obs not in FEATURES:
            raise UserError(f"unknown observation kind '{obs}' for pusht (known: {', '.join(FEATURES)})")
        self.obs_kind = obs
        self.features = FEATURES[obs]
        self.sim = PushTSim()
        self.rollout = AgentRollout(2 * horizon)  # a chunk and a continuation (INSPO's terminal check)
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

    def observation(self) -> Observation:
        if self.obs_kind == "state":
            return {"state": self.sim.features().astype(np.float32)}
        return {"image": self.sim.pixels(), "agent_pos": self.sim.agent_pos.astype(np.float32)}

    def restore(self, state: np.ndarray) -> None:
        """Put the world in a stored demonstration state (agent xy, velocity, block pose) to render it."""
        self.sim.set_state(state[:2], state[2:4], state[4:7])
        self.sim.refresh_shapes()

    def holding_chunk(self, steps: int) -> np.ndarray:
        """A constant target where the PD law (critically damped: kv = 2 sqrt(kp)) stops the disc without
        overshoot: the position plus velocity * kv / kp."""
        target = np.clip(self.sim.agent_pos + self.sim.agent_vel * KV / KP, self.action_low, self.action_high)
        return np.repeat(target[None], steps, axis=0)

    def hold_after(self, chunks: torch.Tensor, steps: int) -> torch.Tensor:
        """(B, T, 2) -> (B, steps, 2): each chunk's last target kept, where the PD law brings the disc to rest."""
        last = chunks[:, -1:].clamp(self.action_low, self.action_high)
        return last.expand(-1, steps, -1)

    def debug_frame(self, size: int, planned: np.ndarray | None, executed: np.ndarray) -> np.ndarray:
        """The table as people see it, with the regions and the executed and planned paths drawn."""
        return view.debug_frame(self.sim, self.regions, size, planned, executed)

    def waypoints(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """The targets themselves, as the agent positions they ask for: (B, T, 1, 2)."""
        return lambda actions: actions.clamp(self.action_low, self.action_high)[..., None, :]

    def probe_actions(self, rng: np.random.Generator, steps: int) -> np.ndarray:
        """Targets wandering from the agent's position, as a policy's chunk would (up to ~20 px a step)."""
        walk = np.cumsum(rng.uniform(-20.0, 20.0, size=(steps, 2)), axis=0)
        return np.clip(self.sim.agent_pos + walk, self.action_low, self.action_high)

    def predictor(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """Chunks (B, T, 2) -> predicted substep agent positions (B, T, 10, 2) from the current state."""
        pos = torch.as_tensor(self.sim.agent_pos, dtype=torch.float32)
        vel = torch.as_tensor(self.sim.agent_vel, dtype=torch.float32)
        # Targets outside the table are clipped by step(); the model sees them as the simulator does.
        return lambda actions: self.rollout(pos.to(actions), vel.to(actions),
                                            actions.clamp(self.action_low, self.action_high))

    def step(self, action: np.ndarray) -> StepOutcome:
        target = np.clip(np.asarray(action, dtype=np.float64), self.action_low, self.action_high)
        path = torch.as_tensor(self.sim.step(target))
        depth = total_violation(self.regions, path) if self.regions else None
        overlap = bool((depth > 0).any()) if depth is not None else False
        cover = self.sim.coverage()
        return StepOutcome(
            task_score=100.0 * float(np.clip(cover / geometry.SUCCESS_COVERAGE, 0.0, 1.0)),
            success=cover > geometry.SUCCESS_COVERAGE,
            violated=overlap and self.constraints_on,
            overlap=overlap,
            violation=max(float(depth.max()), 0.0) if depth is not None else 0.0,
            features=path.numpy(),
        )
