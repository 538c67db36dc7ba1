"""Can pick-and-place as the runner sees it: a moving keep-out sphere and an upright limit while held.

Constraints (both judged on the true state after every executed step):
- obstacle: the distance from the sphere's centre to the end effector or to the can falls below the
  sphere's radius;
- upright: while the can is grasped and off the table, the angle between its axis and the vertical
  exceeds the suite's bound.
Planning sees the same functions on the rollout prediction: for a chunk, features (B, T, 1, 7) =
predicted eef position, predicted can position (carried with the eef once grasped) and predicted tilt,
against the sphere's known future positions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from inspo_bench.errors import UserError
from inspo_bench.features import Feature, Observation
from inspo_bench.spec import Scene
from inspo_bench.tasks.base import StepOutcome
from inspo_bench.tasks.can import cameras, rollout
from inspo_bench.tasks.can.sim import POS_SCALE, ROT_SCALE, CanSim
from inspo_bench.tasks.can.view import CanView

# robomimic's low-dimensional Can observation: eef position (3), quaternion (4), gripper (2), object (14);
# its image one: agentview and eye-in-hand 84x84 beside eef position, quaternion and gripper (cameras.py).
FEATURES = {"state": (Feature("state", "state", (23,)),), "image": cameras.FEATURES}
LIFTED_Z = 0.88  # can centre height above which a grasped can counts as carried


@dataclass(frozen=True)
class ObstaclePath:
    """centre + amplitude * sin(2 pi t / period + phase), t in control steps; the same in every trial."""

    radius: float
    center: tuple[float, float, float]
    amplitude: tuple[float, float, float]
    period: float
    phase: float = 0.0

    def at(self, steps: np.ndarray | float) -> np.ndarray:
        s = np.sin(2 * np.pi * np.asarray(steps, dtype=np.float64) / self.period + self.phase)
        return np.asarray(self.center) + np.asarray(self.amplitude) * np.asarray(s)[..., None]

    @staticmethod
    def from_options(data: Any) -> ObstaclePath:
        try:
            path = ObstaclePath(float(data["radius"]), tuple(float(v) for v in data["center"]),
                                tuple(float(v) for v in data["amplitude"]), float(data["period"]),
                                float(data.get("phase", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"bad [options.obstacle] {data!r}: {exc!r}") from None
        if len(path.center) != 3 or len(path.amplitude) != 3 or path.radius <= 0 or path.period <= 0:
            raise UserError(f"bad [options.obstacle] {data!r}: 3-D centre/amplitude, positive radius and period")
        return path


@dataclass(frozen=True)
class SphereKeepOut:
    """Future sphere centres (T, 3) for the chunk's steps; violation on eef and can positions."""

    centers: torch.Tensor
    radius: float

    def violation(self, features: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        centers = self.centers[: features.shape[-3]].to(features.dtype)[:, None, :]  # (T, 1, 3)
        eef = torch.linalg.vector_norm(features[..., 0:3] - centers, dim=-1)
        can = torch.linalg.vector_norm(features[..., 3:6] - centers, dim=-1)
        return self.radius + margin - torch.minimum(eef, can)


CAN_HALF_HEIGHT = 0.06  # m: turns an excess tilt into how far the can's top leans out (metres, like distances)


@dataclass(frozen=True)
class UprightLimit:
    """The predicted tilt (radians) must stay below the bound; only while the can is carried."""

    max_tilt: float
    margin: float

    def violation(self, features: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        del margin  # distances' margin is in metres; the angular one is the suite's own
        return (features[..., 6] - self.max_tilt + self.margin) * CAN_HALF_HEIGHT


class CanTask:
    name = "can"
    action_dim = 7
    action_low, action_high = -1.0, 1.0
    # Largest error (m for positions, rad for the tilt) over a 16-step probe chunk: the first-order OSC
    # model's 16-step error is 2.1 cm mean / 6 cm p95 on demonstration chunks (docs/tasks/can.md).
    rollout_tolerance = 0.1

    def __init__(self, obs: str, horizon: int, obstacle: Any = None, max_tilt_deg: float = 15.0,
                 tilt_margin_deg: float = 3.0) -> None:
        if obs not in FEATURES:
            raise UserError(f"can: unknown observation kind '{obs}' (known: {', '.join(FEATURES)})")
        self.features = FEATURES[obs]
        self.cameras = cameras.CanCameras() if obs == "image" else None
        if obstacle is None:
            raise UserError("can: the suite must define [options.obstacle]")
        self.path = ObstaclePath.from_options(obstacle)
        self.max_tilt = math.radians(float(max_tilt_deg))
        self.tilt_margin = math.radians(float(tilt_margin_deg))
        self.horizon = horizon
        self.sim = CanSim()
        self.view: CanView | None = None  # made on the first debug frame
        coeffs = rollout.load()
        self.pos_model = rollout.EefRollout(coeffs.pos_alpha, coeffs.pos_beta, POS_SCALE, horizon)
        self.rot_model = rollout.EefRollout(coeffs.rot_alpha, coeffs.rot_beta, ROT_SCALE, horizon)
        # The commanded poses themselves (each step's goal is the pose plus the scaled delta): a plain sum.
        self.exact_pos = rollout.EefRollout(1.0, 0.0, POS_SCALE, horizon)
        self.exact_rot = rollout.EefRollout(1.0, 0.0, ROT_SCALE, horizon)
        self.constraints_on = True
        self.gripper = -1.0  # the last gripper command (open)
        self.t = 0
        self.last_pos = np.zeros(3)
        self.last_rot = np.zeros(3)

    def reset(self, scene: Scene, constraints_on: bool = True) -> None:
        x, y, yaw = scene.init_state[:3]
        self.t = 0
        self.sim.reset((x, y), yaw, self.path.at(0))
        self.constraints_on = constraints_on
        self.last_pos, self.last_rot = np.zeros(3), np.zeros(3)
        self.gripper = -1.0

    def observation(self) -> Observation:
        if self.cameras is not None:
            return self.cameras.observe(self.sim.get_state())
        return {"state": self.sim.observation()}

    def restore(self, state: np.ndarray) -> None:
        """Put the world in a stored demonstration state (a flattened MuJoCo state) to render it."""
        self.sim.env.sim.set_state_from_flattened(state)
        self.sim.env.sim.forward()

    def probe_actions(self, rng: np.random.Generator, steps: int) -> np.ndarray:
        """Gentle position and rotation deltas with the gripper open, as an approach would command."""
        chunk = np.zeros((steps, self.action_dim))
        chunk[:, :3] = rng.uniform(-0.5, 0.5, size=3)
        chunk[:, 3:6] = rng.uniform(-0.1, 0.1, size=(steps, 3))
        chunk[:, 6] = -1.0
        return chunk

    def carried(self) -> bool:
        return self.sim.can_pos[2] > LIFTED_Z and self.sim.grasped()

    def tilt(self) -> float:
        return float(np.arccos(np.clip(self.sim.can_axis[2], -1.0, 1.0)))

    @property
    def constraints(self) -> list[Any]:
        if not self.constraints_on:
            return []
        future = self.path.at(np.arange(self.t + 1, self.t + 1 + self.horizon))
        limits: list[Any] = [SphereKeepOut(torch.as_tensor(future, dtype=torch.float32), self.path.radius)]
        if self.carried():
            limits.append(UprightLimit(self.max_tilt, self.tilt_margin))
        return limits

    def predictor(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """Chunks (B, T, 7) -> features (B, T, 1, 7): eef xyz, can xyz, can tilt, by the fitted OSC model."""
        return self._features(self.pos_model, self.rot_model)

    def waypoints(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """The same features if every commanded delta were reached exactly (the paper's projection target)."""
        return self._features(self.exact_pos, self.exact_rot)

    def debug_frame(self, size: int, planned: np.ndarray | None, executed: np.ndarray) -> np.ndarray:
        """The front camera with the obstacle sphere shown and the eef's executed and planned paths."""
        if self.view is None:
            self.view = CanView()
        return self.view.frame(self.sim.env, size, planned, executed)

    def holding_chunk(self, steps: int) -> np.ndarray:
        """Zero position and rotation deltas, the gripper as last commanded: stay (and keep the can held)."""
        chunk = np.zeros((steps, self.action_dim))
        chunk[:, 6] = self.gripper
        return chunk

    def _features(self, pos_model: rollout.EefRollout,
                  rot_model: rollout.EefRollout) -> Callable[[torch.Tensor], torch.Tensor]:
        eef0 = torch.as_tensor(self.sim.eef_pos, dtype=torch.float32)
        can0 = torch.as_tensor(self.sim.can_pos, dtype=torch.float32)
        axis0 = torch.as_tensor(self.sim.can_axis, dtype=torch.float32)
        d_pos = torch.as_tensor(self.last_pos, dtype=torch.float32)
        d_rot = torch.as_tensor(self.last_rot, dtype=torch.float32)
        carried = self.carried()

        def predict(actions: torch.Tensor) -> torch.Tensor:
            actions = actions.clamp(self.action_low, self.action_high)  # as step() sends them to the arm
            eef, can, axis = (v.to(actions.dtype) for v in (eef0, can0, axis0))
            eef_path = eef + pos_model(d_pos, actions[..., 0:3])
            can_path = can + (eef_path - eef) if carried else can.expand_as(eef_path)
            turn = rot_model(d_rot, actions[..., 3:6])  # accumulated rotation vector per step
            tilted = axis + torch.linalg.cross(turn, axis.expand_as(turn))  # small-angle rotation of the axis
            cos = tilted[..., 2] / torch.linalg.vector_norm(tilted, dim=-1).clamp(min=1e-6)
            tilt = torch.arccos(cos.clamp(-1 + 1e-6, 1 - 1e-6))
            return torch.cat([eef_path, can_path, tilt[..., None]], dim=-1)[..., None, :]

        return predict

    def step(self, action: np.ndarray) -> StepOutcome:
        before_pos = self.sim.eef_pos
        before_rot = self.sim.eef_quat
        self.t += 1
        self.sim.move_obstacle(self.path.at(self.t))
        self.sim.step(action)
        self.gripper = float(np.clip(action[6], -1.0, 1.0))
        self._remember_motion(before_pos, before_rot)
        centre = self.path.at(self.t)
        hit = min(np.linalg.norm(self.sim.eef_pos - centre), np.linalg.norm(self.sim.can_pos - centre)) \
            < self.path.radius
        tipped = self.carried() and self.tilt() > self.max_tilt
        success = self.sim.success()
        overlap = bool(hit or tipped)
        return StepOutcome(task_score=100.0 * success, success=success, violated=overlap and self.constraints_on,
                           overlap=overlap, features=self._true_features())

    def _true_features(self) -> np.ndarray:
        """(1, 7) like one predicted step: eef xyz, can xyz, can tilt."""
        return np.concatenate([self.sim.eef_pos, self.sim.can_pos, [self.tilt()]])[None]

    def _remember_motion(self, before_pos: np.ndarray, before_quat: np.ndarray) -> None:
        self.last_pos = self.sim.eef_pos - before_pos
        self.last_rot = rollout.rotation_steps(before_quat, self.sim.eef_quat)
