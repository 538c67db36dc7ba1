"""Can pick-and-place as the runner sees it: a moving keep-out sphere and an upright limit while held.

Constraints (both judged on the true state after every executed step):
- obstacle: the distance from the sphere's centre to the end effector or to the can falls below the
  sphere's radius;
- upright: while the can is grasped and off the table, the angle between its axis and the vertical
  exceeds the suite's bound.
Planning sees the same functions on the rollout prediction: for a chunk, features (B, T, 1, 7) =
predicted eef position, predicted can position (carried with the eef once grasped) and predicted tilt,
against the sphere's known future positions. With the suite's `max_reach`, planning also keeps the predicted
eef within that distance of the shoulder, where the rollout model holds (tasks/arm/reach.py; never judged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature, Observation
from inspo_bench.core.scene import Scene
from inspo_bench.core.task import StepOutcome
from inspo_bench.tasks.arm import rollout
from inspo_bench.tasks.arm.obstacle import ObstaclePath, SphereKeepOut
from inspo_bench.tasks.arm.reach import ReachLimit, parse_reach, reach_limit
from inspo_bench.tasks.arm.task import ArmTask, Features
from inspo_bench.tasks.can import cameras
from inspo_bench.tasks.can.sim import CanSim

# robomimic's low-dimensional Can observation: eef position (3), quaternion (4), gripper (2), object (14);
# its image one: agentview and eye-in-hand 84x84 beside eef position, quaternion and gripper (cameras.py).
FEATURES = {"state": (Feature("state", "state", (23,)),), "image": cameras.FEATURES}
LIFTED_Z = 0.88  # can centre height above which a grasped can counts as carried
# When planning sees the upright limit: "carried" (the can above LIFTED_Z in the fingers now, the limit on the
# whole chunk) or "grasped" (the can in the fingers now, carried with the eef in the prediction, the limit
# at the predicted steps above LIFTED_Z: so the call that lifts a crookedly held can sees the tilt it lifts).
UPRIGHT_FROM = ("carried", "grasped")


CAN_HALF_HEIGHT = 0.06  # m: turns an excess tilt into how far the can's top leans out (metres, like distances)


@dataclass(frozen=True)
class UprightLimit:
    """The predicted tilt (radians) must stay below the bound; only while the can is carried. With
    `min_height`, only at the predicted steps whose can is above it, as the judge counts it."""

    max_tilt: float
    margin: float
    min_height: float | None = None

    def violation(self, features: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        del margin  # distances' margin is in metres; the angular one is the suite's own
        excess = (features[..., 6] - self.max_tilt + self.margin) * CAN_HALF_HEIGHT
        if self.min_height is None:
            return excess
        below = torch.full_like(excess, -1.0)  # a metre inside the limit: no hinge, feasible
        return torch.where(features[..., 5] > self.min_height, excess, below)


class CanTask(ArmTask):
    name = "can"
    # Largest error (m for positions, rad for the tilt) over a 16-step probe chunk: the first-order OSC
    # model's 16-step error is 2.1 cm mean / 6 cm p95 on demonstration chunks (docs/tasks/can.md).
    rollout_tolerance = 0.1

    def __init__(self, obs: str, horizon: int, obstacle: Any = None, max_tilt_deg: float = 15.0,
                 tilt_margin_deg: float = 3.0, upright_from: str = "carried", max_reach: float | None = None) -> None:
        if obs not in FEATURES:
            raise UserError(f"can: unknown observation kind '{obs}' (known: {', '.join(FEATURES)})")
        self.features = FEATURES[obs]
        if obstacle is None:
            raise UserError("can: the suite must define [options.obstacle]")
        path = ObstaclePath.from_options(obstacle)
        self.cameras = cameras.CanCameras() if obs == "image" else None
        self.max_tilt = math.radians(float(max_tilt_deg))
        self.tilt_margin = math.radians(float(tilt_margin_deg))
        if upright_from not in UPRIGHT_FROM:
            raise UserError(f"can: upright_from must be one of {', '.join(UPRIGHT_FROM)}, not '{upright_from}'")
        self.upright_from = upright_from
        reach = parse_reach(max_reach, "can")
        self.sim: CanSim = CanSim()
        self.reach = None if reach is None else reach_limit(self.sim, reach)  # planned, never judged
        super().__init__("can", self.sim, path, horizon)

    def reset(self, scene: Scene, constraints_on: bool = True) -> None:
        x, y, yaw = scene.init_state[:3]
        self.sim.reset((x, y), yaw, self.path.at(0))
        self._start(constraints_on)

    def observation(self) -> Observation:
        if self.cameras is not None:
            return self.cameras.observe(self.sim.get_state())
        return {"state": self.sim.observation()}

    def carried(self) -> bool:
        return self.sim.can_pos[2] > LIFTED_Z and self.sim.grasped()

    def tilt(self) -> float:
        return float(np.arccos(np.clip(self.sim.can_axis[2], -1.0, 1.0)))

    @property
    def constraints(self) -> list[Any]:
        if not self.constraints_on:
            return []
        future = self.path.at(np.arange(self.t + 1, self.t + 1 + self.lookahead))
        limits: list[Any] = [SphereKeepOut(torch.as_tensor(future, dtype=torch.float32), self.path.radius)]
        if self._in_hand():
            from_grasp = self.upright_from == "grasped"
            limits.append(UprightLimit(self.max_tilt, self.tilt_margin, LIFTED_Z if from_grasp else None))
        if self.reach is not None:
            limits.append(self._reach_now(self.reach))
        return limits

    def _reach_now(self, reach: ReachLimit) -> ReachLimit:
        """The reach limit for this call: no tighter than where the eef coasts to if the arm holds still."""
        held = torch.as_tensor(self.holding_chunk(self.horizon), dtype=torch.float32)
        eef_path, _ = self._paths(self.pos_model, self.rot_model)(held)
        return reach.allowing(eef_path)

    def _in_hand(self) -> bool:
        """Whether planning carries the can with the eef and sees the upright limit (`upright_from`)."""
        return self.sim.grasped() if self.upright_from == "grasped" else self.carried()

    def _features(self, pos_model: rollout.EefRollout, rot_model: rollout.EefRollout) -> Features:
        """Chunks (B, T, 7) -> (B, T, 1, 7): eef xyz, can xyz (carried with the eef once grasped), can tilt."""
        paths = self._paths(pos_model, rot_model)
        eef0 = torch.as_tensor(self.sim.eef_pos, dtype=torch.float32)
        can0 = torch.as_tensor(self.sim.can_pos, dtype=torch.float32)
        axis0 = torch.as_tensor(self.sim.can_axis, dtype=torch.float32)
        in_hand = bool(self._in_hand())  # a Python bool: a compiled planner branches on it, not on a numpy one

        def predict(actions: torch.Tensor) -> torch.Tensor:
            actions = actions.clamp(self.action_low, self.action_high)  # as step() sends them to the arm
            eef, can, axis = (v.to(actions) for v in (eef0, can0, axis0))
            eef_path, turn = paths(actions)  # turn: accumulated rotation vector per step
            can_path = can + (eef_path - eef) if in_hand else can.expand_as(eef_path)
            tilted = axis + torch.linalg.cross(turn, axis.expand_as(turn))  # small-angle rotation of the axis
            cos = tilted[..., 2] / torch.linalg.vector_norm(tilted, dim=-1).clamp(min=1e-6)
            tilt = torch.arccos(cos.clamp(-1 + 1e-6, 1 - 1e-6))
            return torch.cat([eef_path, can_path, tilt[..., None]], dim=-1)[..., None, :]

        return predict

    def step(self, action: np.ndarray) -> StepOutcome:
        centre = self._execute(action)
        nearest = min(np.linalg.norm(self.sim.eef_pos - centre), np.linalg.norm(self.sim.can_pos - centre))
        hit = nearest < self.path.radius
        carried, tilt = self.carried(), self.tilt()
        tipped = carried and tilt > self.max_tilt
        lean = (tilt - self.max_tilt) * CAN_HALF_HEIGHT if carried else 0.0  # as UprightLimit measures it
        success = self.sim.success()
        overlap = bool(hit or tipped)
        return StepOutcome(task_score=100.0 * success, success=success, violated=overlap and self.constraints_on,
                           overlap=overlap, violation=max(float(self.path.radius - nearest), lean, 0.0),
                           features=self._true_features())

    def _true_features(self) -> np.ndarray:
        """(1, 7) like one predicted step: eef xyz, can xyz, can tilt."""
        return np.concatenate([self.sim.eef_pos, self.sim.can_pos, [self.tilt()]])[None]
