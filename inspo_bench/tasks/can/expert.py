"""A scripted pick-and-place expert with per-episode style: approach, descend, grasp, lift, transport
(straight or via a side waypoint, with random pauses, some tilting the wrist now and then), lower, release, retreat.

It commands OSC_POSE deltas by proportional control of the end-effector pose, with a per-episode speed
cap, so demonstrations vary in path, height, speed and wrist tilt for a generative policy to learn.
Pauses and tilts that come and go matter most: from any point of a transport the data show going on
and waiting a while (then going on at a new pace), tilted and upright, so the policy's noise can choose
when to pass a moving obstacle and how to hold the can; without them the future of a transport is fixed
by the state, and steering the noise has little to choose from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from inspo_bench.tasks.arm.expert import pose_command, run_expert
from inspo_bench.tasks.can.sim import CanSim

__all__ = ["CanExpert", "Style", "run_expert"]

GOAL_XY = (0.175, 0.37)  # inside the can's target quadrant of bin 2 (its centre is at the arm's reach limit)
OPEN, CLOSE = -1.0, 1.0
TILT_SWITCH = 0.04  # chance per transport step that a tilting style straightens up, or tilts again


@dataclass(frozen=True)
class Style:
    speed: float  # largest |action| on position axes
    hover: float  # approach height above the can (m)
    height: float  # transport height (m)
    side: float  # lateral waypoint offset in x during transport (m), 0 = straight
    tilt: float  # wrist tilt (rad) about x during transport, 0 = upright
    hesitation: float  # chance per transport step of starting a pause, 0 = never
    goal: tuple[float, float]

    @staticmethod
    def sample(rng: np.random.Generator) -> Style:
        return Style(speed=float(rng.uniform(0.6, 1.0)), hover=float(rng.uniform(0.06, 0.14)),
                     height=float(rng.uniform(1.0, 1.1)), side=float(rng.choice([0.0, rng.uniform(-0.08, 0.08)])),
                     tilt=float(rng.uniform(0.15, 0.4)) * (1 if rng.random() < 0.5 else -1) if rng.random() < 0.35
                     else 0.0,
                     hesitation=0.0 if rng.random() < 0.25 else float(rng.uniform(0.02, 0.06)),
                     goal=(GOAL_XY[0] + float(rng.uniform(-0.02, 0.02)), GOAL_XY[1] + float(rng.uniform(-0.02, 0.02))))


class CanExpert:
    """Stateful: call `act(sim)` once per control step; `done` once the release and retreat are over.

    Recording (`run_expert`) goes on after the first success until then: the expert drops the can into
    the bin, which counts as success the moment it falls, so demonstrations cut there never show the
    gripper leaving, and a policy that sets the can down instead waits beside it until the time limit."""

    def __init__(self, style: Style, rng: np.random.Generator) -> None:
        self.style, self.rng = style, rng
        self.phase, self.timer = "approach", 0
        self.upright: Rotation | None = None
        self.waypoints: list[np.ndarray] = []
        self.done = False
        self.speed = style.speed
        self.pause = 0
        self.tilted = True

    def _move(self, sim: CanSim, target: np.ndarray, tilt: float, grip: float) -> np.ndarray:
        assert self.upright is not None
        return pose_command(sim, target, Rotation.from_rotvec([tilt, 0.0, 0.0]) * self.upright, grip, self.speed)

    def _reached(self, sim: CanSim, target: np.ndarray, tol: float) -> bool:
        return bool(np.linalg.norm(target - sim.eef_pos) < tol)

    def _toward(self, sim: CanSim, target: np.ndarray, tol: float, patience: int | None, then: str,
                grip: float) -> np.ndarray:
        """Move upright to `target`; the next phase starts once within `tol` (or after `patience` steps)."""
        if self._reached(sim, target, tol) or (patience is not None and self.timer > patience):
            self._next(then)
        return self._move(sim, target, 0.0, grip)

    def act(self, sim: CanSim) -> np.ndarray:
        if self.upright is None:
            self.upright = Rotation.from_quat(sim.eef_quat)
        s, can = self.style, sim.can_pos
        self.timer += 1
        if self.phase == "approach":
            return self._toward(sim, np.array([can[0], can[1], can[2] + s.hover]), 0.015, None, "descend", OPEN)
        if self.phase == "descend":
            return self._toward(sim, np.array([can[0], can[1], can[2] + 0.005]), 0.008, 40, "grasp", OPEN)
        if self.phase == "grasp":
            if self.timer > 10:
                self._next("lift")
                self.lift_xy = sim.eef_pos[:2].copy()
            return self._move(sim, sim.eef_pos, 0.0, CLOSE)
        goal = np.array([s.goal[0], s.goal[1], s.height])
        if self.phase == "lift":
            target = np.array([self.lift_xy[0], self.lift_xy[1], s.height])
            if sim.eef_pos[2] > s.height - 0.03:
                self._next("transport")
                middle = (target + goal) / 2 + np.array([s.side, 0.0, 0.0])
                self.waypoints = [middle, goal] if s.side else [goal]
            return self._move(sim, target, 0.0, CLOSE)
        if self.phase == "transport":
            target = self.waypoints[0]
            progress = np.clip((sim.eef_pos[1] - self.lift_xy[1]) / max(goal[1] - self.lift_xy[1], 1e-6), 0, 1)
            tilt = s.tilt * np.sin(np.pi * progress) * self._tilting()  # up mid-way, upright over the bin
            if self._hesitates():
                self.timer -= 1  # waiting does not count toward the stall limit
                return self._move(sim, sim.eef_pos, tilt, CLOSE)  # no position delta: the arm comes to rest
            stalled = self.timer > 90  # e.g. a goal at the edge of the arm's reach: close enough, go on
            if stalled or self._reached(sim, target, 0.02 if len(self.waypoints) > 1 else 0.012):
                self.timer = 0
                self.waypoints.pop(0)
                if not self.waypoints:
                    self._next("lower")
            return self._move(sim, target, tilt, CLOSE)
        if self.phase == "lower":
            return self._toward(sim, np.array([s.goal[0], s.goal[1], 0.95]), 0.015, 40, "release", CLOSE)
        if self.phase == "release":
            if self.timer > 8:
                self._next("retreat")
            return self._move(sim, sim.eef_pos, 0.0, OPEN)
        target = np.array([s.goal[0], s.goal[1], 1.05])
        if self.timer > 15:
            self.done = True
        return self._move(sim, target, 0.0, OPEN)

    def _tilting(self) -> float:
        """A tilting style straightens up and tilts again at random, so from any wrist pose of a transport
        the data show the upright way on as well (the policy's noise can choose it)."""
        if self.style.tilt and self.rng.random() < TILT_SWITCH:
            self.tilted = not self.tilted
        return 1.0 if self.tilted else 0.0

    def _hesitates(self) -> bool:
        """Stop for 4-20 steps now and then during transport, and go on at a new pace afterwards.

        A pause commands zero position deltas rather than a return to where it began: holding a point
        pulls the arm back after its overshoot, and a policy learnt from that found it could back away
        from the goal (INSPO did, to keep clear of the sphere, until the time ran out)."""
        if self.pause == 0 and self.style.hesitation and self.rng.random() < self.style.hesitation:
            self.pause = int(self.rng.integers(4, 21))
            self.speed = float(self.rng.uniform(0.5, 1.0))
        if self.pause == 0:
            return False
        self.pause -= 1
        return True

    def _next(self, phase: str) -> None:
        self.phase, self.timer = phase, 0
