"""A scripted lifting expert with per-episode style: turn the wrist square to the block's faces where it
starts, approach at a low hover height, descend, grasp, lift to a height either straight up or drifting
sideways, then hold.

Styles vary the approach height, the speeds and above all the lift's sideways offset: half the
demonstrations lift straight up, the rest drift 5-10 cm toward or away from the robot (x) as they rise;
x, not y, because the closed fingers sit 3.3 cm either side of the block in y, and a drift along them
would bring the inner finger into the sphere. A drifting lift first rises straight by 0-6 cm: so from a
block already partly lifted straight up the data still show a way round (without it, steering that
began a straight lift found no drift left in the policy and stopped under the sphere). The wrist turns by
the block's yaw folded into +-45 degrees (the cube looks the same every quarter turn): a policy whose
fingers closed on a block turned 50-65 degrees without it lost the block. It turns before it moves: a
policy that learned to turn while approaching came down off the block's centre and pushed it away. The deployment
sphere sits over the block where a straight lift passes, so the policy's noise has a way around it on
either side, which steering can choose without ever having seen the sphere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from inspo_bench.tasks.arm.expert import pose_command, run_expert
from inspo_bench.tasks.lift.sim import LiftSim

__all__ = ["LiftExpert", "Style", "run_expert"]

OPEN, CLOSE = -1.0, 1.0
TURNED = np.radians(2.0)  # the wrist's turn counts as done within this of the wanted heading
PHASE_CAP = 30  # steps after which the turn or the descent counts as done even short of its target
DRIFT_AT_MAX = 0.06  # m: a drifting lift veers after rising straight by up to this much
GRASP_STEPS = 10  # steps the gripper closes on the block, standing still, before the lift begins


@dataclass(frozen=True)
class Style:
    speed: float  # largest |action| on position axes while approaching
    hover: float  # approach height above the cube's centre (m)
    lift_speed: float  # largest |action| on position axes while lifting
    height: float  # the lift's end height of the eef (m)
    side: float  # offset of the lift's end point along x (m), 0 = straight up
    drift_at: float = 0.0  # how far (m) the block rises straight before a drifting lift veers

    @staticmethod
    def sample(rng: np.random.Generator) -> Style:
        side = 0.0 if rng.random() < 0.5 else float(rng.uniform(0.05, 0.10)) * (1 if rng.random() < 0.5 else -1)
        return Style(speed=float(rng.uniform(0.6, 1.0)), hover=float(rng.uniform(0.03, 0.07)),
                     lift_speed=float(rng.uniform(0.4, 1.0)), height=float(rng.uniform(0.97, 1.03)), side=side,
                     drift_at=float(rng.uniform(0.0, DRIFT_AT_MAX)))


def square_to(yaw: float) -> Rotation:
    """The turn about the world's z axis that squares the fingers to a cube at heading `yaw`: the
    smallest one, since a quarter turn brings the cube back to itself."""
    return Rotation.from_euler("z", (yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4)


class LiftExpert:
    """Stateful: call `act(sim)` once per control step; `done` once the block has been held long enough."""

    def __init__(self, style: Style) -> None:
        self.style = style
        self.phase, self.timer = "turn", 0
        self.start = np.zeros(3)
        self.wrist: Rotation | None = None  # the orientation it holds: start's, squared to the block
        self.grasp_xy, self.grasp_z = np.zeros(2), 0.0
        self.drifting = False
        self.done = False

    def _move(self, sim: LiftSim, target: np.ndarray, grip: float, speed: float) -> np.ndarray:
        assert self.wrist is not None
        return pose_command(sim, target, self.wrist, grip, speed)

    def act(self, sim: LiftSim) -> np.ndarray:
        if self.wrist is None:
            self.wrist = square_to(sim.cube_yaw) * Rotation.from_quat(sim.eef_quat)
            self.start = sim.eef_pos.copy()
        s, cube = self.style, sim.cube_pos
        self.timer += 1
        if self.phase == "turn":
            if (self.wrist * Rotation.from_quat(sim.eef_quat).inv()).magnitude() < TURNED or self.timer > PHASE_CAP:
                self._next("approach")
            return self._move(sim, self.start, OPEN, s.speed)
        if self.phase == "approach":
            target = np.array([cube[0], cube[1], cube[2] + s.hover])
            if np.linalg.norm(target - sim.eef_pos) < 0.012:
                self._next("descend")
            return self._move(sim, target, OPEN, s.speed)
        if self.phase == "descend":
            target = np.array([cube[0], cube[1], cube[2] - 0.005])
            if np.linalg.norm(target - sim.eef_pos) < 0.008 or self.timer > PHASE_CAP:
                self._next("grasp")
            return self._move(sim, target, OPEN, s.speed)
        if self.phase == "grasp":
            if self.timer > GRASP_STEPS:
                self._next("lift")
                self.grasp_xy, self.grasp_z = sim.eef_pos[:2].copy(), float(sim.eef_pos[2])
            return self._move(sim, sim.eef_pos, CLOSE, s.speed)
        self.drifting = self.drifting or sim.eef_pos[2] >= self.grasp_z + s.drift_at
        target = np.array([self.grasp_xy[0] + (s.side if self.drifting else 0.0), self.grasp_xy[1], s.height])
        self.done = sim.success()
        return self._move(sim, target, CLOSE, s.lift_speed)

    def _next(self, phase: str) -> None:
        self.phase, self.timer = phase, 0
