"""Lift as the runner sees it: lift the block 10 cm and hold it, past a static sphere placed over the block
where a straight lift passes (jittered per trial), introduced only at deployment.

Constraint (judged on the true state after every executed step): the sphere's centre comes within its
radius of the end effector, either fingertip or the block's centre. Planning sees the same function on
the rollout prediction: for a chunk, features (B, T, 1, 12) = predicted eef, block (carried with the eef
once grasped) and fingertip positions (the eef plus their offset now, turned with the wrist), against the
sphere's centre.
The sphere is not in the observation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature, Observation
from inspo_bench.core.scene import Scene
from inspo_bench.core.task import StepOutcome
from inspo_bench.tasks.arm import rollout
from inspo_bench.tasks.arm.obstacle import ObstaclePath, SphereKeepOut
from inspo_bench.tasks.arm.task import ArmTask, Features
from inspo_bench.tasks.lift.sim import OBS_DIM, LiftSim

FEATURES = {"state": (Feature("state", "state", (OBS_DIM,)),)}
POINTS = 4  # eef, block, two fingertips


class LiftTask(ArmTask):
    name = "lift"
    # Largest error (m) over a 16-step probe chunk, as for Can's first-order OSC model (docs/tasks/lift.md).
    rollout_tolerance = 0.1

    def __init__(self, obs: str, horizon: int, obstacle: Any = None) -> None:
        if obs not in FEATURES:
            raise UserError(f"lift: unknown observation kind '{obs}' (known: {', '.join(FEATURES)})")
        self.features = FEATURES[obs]
        try:
            self.radius, self.height = float(obstacle["radius"]), float(obstacle["height"])
            self.jitter = float(obstacle.get("jitter", 0.0))
        except (KeyError, TypeError, ValueError, AttributeError):
            raise UserError(f"lift: [options.obstacle] needs radius, height (m) and optional jitter (m), "
                            f"got {obstacle!r}") from None
        if self.radius <= 0 or self.jitter < 0:
            raise UserError("lift: [options.obstacle] needs radius > 0 and jitter >= 0")
        self.sim: LiftSim = LiftSim(self.radius)
        super().__init__("lift", self.sim, ObstaclePath(self.radius, (0.0, 0.0, self.height)), horizon)

    def sphere_centre(self, scene: Scene) -> np.ndarray:
        """Over the block's start, at the suite's height, moved by the trial's jitter."""
        x, y, _, *jitter = scene.init_state
        return np.array([x, y, self.height]) + self.jitter * np.asarray(jitter, dtype=np.float64)

    def reset(self, scene: Scene, constraints_on: bool = True) -> None:
        x, y, yaw = scene.init_state[:3]
        self.path = ObstaclePath(self.radius, tuple(float(v) for v in self.sphere_centre(scene)))
        self.sim.reset((x, y), yaw, self.path.at(0))
        self._start(constraints_on)

    def observation(self) -> Observation:
        return {"state": self.sim.observation()}

    @property
    def constraints(self) -> list[Any]:
        if not self.constraints_on:
            return []
        centre = torch.as_tensor(self.path.at(np.zeros(self.lookahead)), dtype=torch.float32)
        return [SphereKeepOut(centre, self.radius, POINTS)]

    def _features(self, pos_model: rollout.EefRollout, rot_model: rollout.EefRollout) -> Features:
        return self._gripper_and_object(pos_model, rot_model, self.sim.cube_pos, self.sim.grasped())

    def step(self, action: np.ndarray) -> StepOutcome:
        centre = self._execute(action)
        return self._sphere_outcome(centre, self._true_gripper_and_object(self.sim.cube_pos), self.radius)
