"""A scripted LIBERO-Spatial expert on privileged state with per-episode style: pinch the bowl's rim from
above, lift to a carry height, carry it to the plate straight or past a waypoint to either side, lower it
onto the plate, let go and rise.

The fingers close along the world's y axis, so the expert grasps the rim where its wall runs along x: at
the bowl's centre plus or minus one rim radius in y, with the fingers half closed first so that the outer
one clears a drawer's wall or a box beside the bowl. Which rim point: the first, in the task's order, from
which a rehearsal lifts the bowl, the order putting first the point that lifts from the most initial states,
so that nearly the same states seldom lead the demonstrations to opposite sides of the bowl (a policy
trained on such a coin toss comes down between the two).
Styles vary the approach height, the carry height, the speeds, a lateral waypoint (none, or 6-12 cm to
either side of the carry's midpoint) and pauses during the carry, so the policy's noise has ways around an
obstacle on the carry path and a reason to wait.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from inspo_bench.tasks.arm.expert import pose_command, run_expert
from inspo_bench.tasks.arm.obstacle import ObstaclePath
from inspo_bench.tasks.libero_spatial.sim import BOWL, CLOSE, NARROW, OPEN, PLATE, LiberoSim

__all__ = ["Detour", "LiberoExpert", "Style", "run_expert"]

RIM = 0.047  # m: the bowl's rim radius (its wall's collision boxes)
GRASP_Z = 0.03  # m: the grip site above the bowl's origin when pinching the rim
APPROACH_CLEARANCE = 0.12  # m: the least height of the approach over the bowl's origin
PLACE_Z = 0.045  # m: the grip site above the plate's origin when the bowl rests on it
GRIP_STEPS = 10  # steps the gripper closes (or opens) standing still
REHEARSAL_STEPS = 150  # steps a rehearsal of the grasp may take to reach the carry
# Where on the rim to pinch: the side of the bowl's centre in y, and the angle (rad) turned from the y axis
# about the bowl's centre.
RIM_CANDIDATES = tuple((side, angle) for angle in (0.0, 0.45, -0.45) for side in (1.0, -1.0))
# Per task, the order in which to try them: most lifts first over the first 20 official initial states
# (benchmarks/libero_rim_points.py), where the fixed order split a task's demonstrations between points.
RIM_ORDER: dict[int, tuple[int, ...]] = {4: (4, 0, 3, 2, 1, 5), 6: (0, 2, 4, 3, 1, 5), 9: (1, 3, 5, 0, 2, 4)}
FIXED_ORDER = tuple(range(len(RIM_CANDIDATES)))  # the other tasks' demonstrations all pinch the first point
LIFTED = 0.03  # m: the bowl risen this far above its start by the carry means the grasp holds
PHASE_CAP = 60  # steps after which a move counts as done even short of its target
STALL_STEPS, STALL_M = 8, 0.004  # a move that got no further than this in as many steps is as far as it goes
REACHED = 0.01  # m


@dataclass(frozen=True)
class Style:
    speed: float  # largest |action| on position axes while approaching
    hover: float  # approach height above the rim (m)
    carry_speed: float  # largest |action| on position axes while carrying
    carry_height: float  # how far (m) the bowl is carried above the higher of its start and the plate
    side: float  # lateral waypoint offset from the carry's midpoint (m), 0 = straight
    pause_chance: float  # chance per carry step of a pause
    pause_steps: int

    @staticmethod
    def sample(rng: np.random.Generator) -> Style:
        side = 0.0 if rng.random() < 0.4 else float(rng.uniform(0.06, 0.12)) * (1 if rng.random() < 0.5 else -1)
        return Style(speed=float(rng.uniform(0.8, 1.0)), hover=float(rng.uniform(0.03, 0.08)),
                     carry_speed=float(rng.uniform(0.7, 1.0)), carry_height=float(rng.uniform(0.08, 0.15)),
                     side=side,
                     pause_chance=0.0 if rng.random() < 0.4 else float(rng.uniform(0.01, 0.03)),
                     pause_steps=int(rng.integers(3, 9)))

    @staticmethod
    def nominal() -> Style:
        """The middle of every range, a straight carry and no pauses: the motion the obstacle is laid across."""
        return Style(speed=0.9, hover=0.055, carry_speed=0.85, carry_height=0.115, side=0.0, pause_chance=0.0,
                     pause_steps=0)


WANDER_PHASES = ("approach", "descend", "lift", "carry", "lower")  # the arm moves toward a target: it can correct
WANDER_RHO = 0.8  # step-to-step correlation of the wander, so that it drifts the arm a few centimetres


@dataclass
class Wander:
    """A perturbation of the expert's executed position command (`run_expert(perturb=...)`): AR(1) noise of
    stationary std `scale` (action units) on the three position entries, only in the phases that servo to a
    target (never while the fingers close or open), so the expert's next commands bring the arm back."""

    scale: float
    rng: np.random.Generator

    def __post_init__(self) -> None:
        self.offset = np.zeros(3)

    def __call__(self, expert: LiberoExpert, action: np.ndarray) -> np.ndarray:
        if self.scale <= 0 or expert.phase not in WANDER_PHASES:
            return action
        fresh = self.rng.standard_normal(3) * self.scale * np.sqrt(1 - WANDER_RHO ** 2)
        self.offset = WANDER_RHO * self.offset + fresh
        executed = action.copy()
        executed[:3] = np.clip(action[:3] + self.offset, -1.0, 1.0)
        return executed


class LiberoExpert:
    """Stateful: call `act(sim)` once per control step; `done` once it has let go of the bowl and risen."""

    def __init__(self, style: Style, rng: np.random.Generator, rim: tuple[float, float] | None = None) -> None:
        self.style, self.rng = style, rng
        self.rim = rim  # (side in y, angle): given to a rehearsal, found by rehearsals otherwise
        self.phase, self.timer, self.pausing = "approach", 0, 0
        self.trail: list[np.ndarray] = []  # the grip site since the current move began
        self.wrist: Rotation | None = None
        self.offset = np.zeros(3)  # the grip site relative to the bowl's origin once grasped
        self.lift_base = 0.0  # the higher of the bowl's and the plate's heights when grasped
        self.carry_z = 0.0  # the grip site's height for the carry
        self.start_z = 0.0
        self.waypoints: list[np.ndarray] = []
        self.done = False

    def _move(self, sim: LiberoSim, target: np.ndarray, grip: float, speed: float) -> np.ndarray:
        assert self.wrist is not None
        return pose_command(sim, target, self.wrist, grip, speed)

    def act(self, sim: LiberoSim) -> np.ndarray:
        s = self.style
        if self.wrist is None:
            self.wrist = Rotation.from_quat(sim.eef_quat)
            self.rim = self.rim or self._free_rim(sim)
            self.start_z = float(sim.eef_pos[2])
        bowl, plate = sim.pos(BOWL), sim.pos(PLATE)
        assert self.rim is not None
        (side, angle), grasp = self.rim, bowl.copy()
        grasp += [RIM * np.sin(angle), side * RIM * np.cos(angle), GRASP_Z]
        self.timer += 1
        if self.phase == "approach":  # over the grasp, no lower than the start (the arm clears fixtures) and
            # well over the bowl (one on the cabinet stands nearly as high as the start: fingers skimming its
            # rim on the way push it off)
            target = np.array([*grasp[:2], max(grasp[2] + s.hover, self.start_z, bowl[2] + APPROACH_CLEARANCE)])
            return self._toward(sim, target, NARROW, s.speed, "descend")
        if self.phase == "descend":
            return self._toward(sim, grasp, NARROW, 0.7 * s.speed, "grasp")
        if self.phase == "grasp":
            if self.timer > GRIP_STEPS:
                self._next("lift")
                self.offset = sim.eef_pos - bowl
                self.lift_base = max(plate[2], bowl[2])
                self.carry_z = self.lift_base + GRASP_Z + s.carry_height
            return self._move(sim, sim.eef_pos, CLOSE, s.speed)
        if self.phase == "lift":
            target = np.array([*sim.eef_pos[:2], self.carry_z])
            action = self._toward(sim, target, CLOSE, s.carry_speed, "carry")
            if self.phase == "carry":
                self.waypoints = self._carry_path(sim, plate)
            return action
        if self.phase == "carry":
            if self.pausing > 0 or (self.waypoints and self.rng.random() < s.pause_chance):
                self.pausing = self.pausing - 1 if self.pausing > 0 else s.pause_steps
                self.trail = []
                return self._move(sim, sim.eef_pos, CLOSE, s.carry_speed)
            target = self.waypoints[0]
            if self._reached(sim, target, 2 * REACHED) or self._stalled(sim) or self.timer > PHASE_CAP:
                self.waypoints.pop(0)
                self.timer, self.trail = 0, []
                if not self.waypoints:
                    self._next("lower")
            return self._move(sim, target, CLOSE, s.carry_speed)
        if self.phase == "lower":  # servo the bowl itself over the plate: it may have swung in the grasp
            target = np.array([*(sim.eef_pos[:2] + plate[:2] - bowl[:2]), plate[2] + PLACE_Z])
            centred = np.linalg.norm(plate[:2] - bowl[:2]) < REACHED
            if (centred and self._reached(sim, target)) or self.timer > PHASE_CAP:
                self._next("release")
            return pose_command(sim, target, Rotation.from_quat(sim.eef_quat), CLOSE, s.carry_speed)
        if self.phase == "release":
            if self.timer > GRIP_STEPS:
                self._next("retreat")
            return self._move(sim, sim.eef_pos, OPEN, s.speed)
        target = np.array([*sim.eef_pos[:2], plate[2] + PLACE_Z + 0.1])
        self.done = self.done or self._reached(sim, target, 2 * REACHED) or self.timer > PHASE_CAP
        return self._move(sim, target, OPEN, s.speed)

    def _free_rim(self, sim: LiberoSim) -> tuple[float, float]:
        """The first rim point, in the task's order, from which a rehearsal from this very state grasps and
        lifts the bowl: a cabinet, a drawer's wall or a box beside the bowl can block the fingers or the hand
        at some of them. The rehearsal replays the trial's reset, so the episode itself starts from the same
        state."""
        candidates = [RIM_CANDIDATES[k] for k in RIM_ORDER.get(sim.task.index, FIXED_ORDER)]
        for side, angle in candidates:
            if self.lifts(sim, side, angle):
                return side, angle
        return candidates[0]

    def lifts(self, sim: LiberoSim, side: float, angle: float) -> bool:
        """Whether a rehearsal of the grasp at this rim point lifts the bowl (the state is restored after)."""
        trial = LiberoExpert(replace(self.style, pause_chance=0.0), self.rng, rim=(side, angle))
        lifted = False
        for _ in range(REHEARSAL_STEPS):
            sim.step(trial.act(sim))
            if trial.phase == "carry":
                lifted = bool(sim.pos(BOWL)[2] > trial.lift_base + LIFTED)
                break
        sim.replay_reset()
        return lifted

    def _carry_path(self, sim: LiberoSim, plate: np.ndarray) -> list[np.ndarray]:
        """Waypoints of the grip site from here to over the plate, at the carry height."""
        start = sim.eef_pos.copy()
        end = np.array([plate[0] + self.offset[0], plate[1] + self.offset[1], start[2]])
        if self.style.side == 0.0:
            return [end]
        along = (end - start)[:2]
        normal = np.array([-along[1], along[0]]) / max(np.linalg.norm(along), 1e-6)
        middle = (start + end) / 2 + np.array([*(self.style.side * normal), 0.0])
        return [middle, end]

    def _reached(self, sim: LiberoSim, target: np.ndarray, within: float = REACHED) -> bool:
        return bool(np.linalg.norm(target - sim.eef_pos) < within)

    def _stalled(self, sim: LiberoSim) -> bool:
        """The arm has stopped short of its target (a joint limit, or the hand against a fixture): moving on
        beats waiting out the phase's cap."""
        self.trail.append(sim.eef_pos)
        return len(self.trail) > STALL_STEPS and bool(np.linalg.norm(self.trail[-1] - self.trail[-1 - STALL_STEPS])
                                                      < STALL_M)

    def _toward(self, sim: LiberoSim, target: np.ndarray, grip: float, speed: float, then: str) -> np.ndarray:
        if self._reached(sim, target) or self._stalled(sim) or self.timer > PHASE_CAP:
            self._next(then)
        return self._move(sim, target, grip, speed)

    def _next(self, phase: str) -> None:
        self.phase, self.timer, self.trail = phase, 0, []


# The detour around a sweeping sphere (Detour): the arm keeps the sphere's surface DETOUR_CLEARANCE (m) from the
# grip site, the fingertips and the bowl over the sphere's next DETOUR_LOOKAHEAD steps, the points assumed to go
# on at their last step's velocity; inside it the position command is pushed straight away from the sphere's
# nearest future centre, tilted upward by DETOUR_RISE, with strength up to DETOUR_PUSH action units, and the
# command's part that closes in on the sphere dropped: the arm slides past it or backs off.
DETOUR_CLEARANCE = 0.03
DETOUR_LOOKAHEAD = 10
DETOUR_RISE = 1.0
DETOUR_PUSH = 1.0


@dataclass
class Detour:
    """The expert with a sphere on a known path (privileged, as the steerers know it): its commands are
    the expert's, pushed away from the sphere wherever it comes near, so that a demonstration shows the arm
    yielding to, rising over or waiting out the sweep and then carrying on, which are the states a steered
    policy reaches. `clearance` is the least distance (m) of a point to the sphere's surface so far."""

    inner: LiberoExpert
    path: ObstaclePath

    def __post_init__(self) -> None:
        self.t = 0
        self.last: np.ndarray | None = None
        self.clearance = np.inf

    @property
    def done(self) -> bool:
        return self.inner.done

    @property
    def phase(self) -> str:
        return self.inner.phase

    def act(self, sim: LiberoSim) -> np.ndarray:
        points, t = sim.guarded_points(sim.pos(BOWL)), self.t
        self.clearance = min(self.clearance,
                             float(np.linalg.norm(points - self.path.at(t), axis=1).min()) - self.path.radius)
        velocity = np.zeros_like(points) if self.last is None else points - self.last
        self.last, self.t = points, t + 1
        action = self.inner.act(sim)
        ahead = np.arange(1, DETOUR_LOOKAHEAD + 1)
        future = points[None] + ahead[:, None, None] * velocity[None]  # (K, points, 3)
        centres = self.path.at(t + ahead)[:, None, :]  # (K, 1, 3): where the sphere is after each step
        gaps = np.linalg.norm(future - centres, axis=-1) - self.path.radius
        k, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
        if gaps[k, j] >= DETOUR_CLEARANCE:
            return action
        away = points[j] - centres[k, 0]
        away = away / max(float(np.linalg.norm(away)), 1e-9) + np.array([0.0, 0.0, DETOUR_RISE])
        away /= float(np.linalg.norm(away))
        strength = DETOUR_PUSH * min(1.0, (DETOUR_CLEARANCE - gaps[k, j]) / DETOUR_CLEARANCE + 0.5)
        pushed = action.copy()
        toward = min(0.0, float(action[:3] @ away))  # the command's part that closes in on the sphere is dropped
        pushed[:3] = np.clip(action[:3] - toward * away + strength * away, -1.0, 1.0)
        return pushed

