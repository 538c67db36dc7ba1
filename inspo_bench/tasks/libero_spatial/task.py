"""LIBERO-Spatial as the runner sees it: pick the black bowl up and place it on the plate while a sphere
sweeps across the carry (scenes.py lays its path per task).

Constraint (judged on the true state after every executed step): the sphere's centre comes within its
radius of the grip site, either fingertip or the target bowl's origin (the bowl's body, at the centre of
its base). Planning sees the same function on the rollout prediction: features (B, T, 1, 12) = predicted
grip site, bowl (carried with the gripper once grasped) and fingertip positions, against the sphere's known
future centres. The sphere has no physical effect; whether the policy's cameras draw it is the suite's
`render_obstacle`.
"""

from __future__ import annotations

import gc
import hashlib
from typing import Any

import numpy as np
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature, Observation
from inspo_bench.core.scene import Scene, derive_seed
from inspo_bench.core.task import StepOutcome
from inspo_bench.tasks.arm import rollout
from inspo_bench.tasks.arm.obstacle import ObstaclePath, SphereKeepOut
from inspo_bench.tasks.arm.task import ArmTask, Features
from inspo_bench.tasks.libero_spatial import cameras
from inspo_bench.tasks.libero_spatial.libero import TaskInfo, spatial_tasks
from inspo_bench.tasks.libero_spatial.scenes import sweep_path
from inspo_bench.tasks.libero_spatial.sim import BOWL, LiberoSim

# The low-dimensional observation: eef position (3), quaternion (4), gripper (2) and LIBERO's object state
# (70: every object's position, quaternion and pose relative to the eef), beside the instruction.
STATE_DIM = 79
FEATURES = {"state": (Feature("state", "state", (STATE_DIM,)), Feature("instruction", "language")),
            "image": cameras.FEATURES}
POINTS = 4  # grip site, bowl, two fingertips
# Worlds of each kind (physics, cameras) a process keeps: a task's pair holds ~1.2 GB here, so a process that
# visits every task would hold ~12 GB, and two such processes more than this machine has. Dropped pairs are
# freed (measured: one row of each of 7 tasks rendered in turn, 5.6 GB from the third task on).
KEPT_WORLDS = 3
PARKED = (0.0, 0.0, -1.0)
# A demonstration row's distractor sphere (restore, rendered suites): offsets (m) from the grip site, x y z low
# and high. The trials' sphere passes 0-10 cm from the grip site during the carry and 10-30 cm away before it.
DISTRACTOR_BOX = ((-0.25, -0.25, -0.05), (0.25, 0.25, 0.15))
DISTRACTOR_CLEARANCE = 0.02


class LiberoSpatialTask(ArmTask):
    name = "libero_spatial"
    # Largest error (m) over a probe chunk, as for Can's first-order OSC model (docs/tasks/libero_spatial.md).
    rollout_tolerance = 0.1

    def __init__(self, obs: str, horizon: int, obstacle: Any = None, render_obstacle: bool = False) -> None:
        if obs not in FEATURES:
            raise UserError(f"libero_spatial: unknown observation kind '{obs}' (known: {', '.join(FEATURES)})")
        self.features, self.images = FEATURES[obs], obs == "image"
        try:
            self.radius, self.amplitude = float(obstacle["radius"]), float(obstacle["amplitude"])
            self.period = float(obstacle["period"])
        except (KeyError, TypeError, ValueError, AttributeError):
            raise UserError(f"libero_spatial: [options.obstacle] needs radius and amplitude (m) and period "
                            f"(control steps), got {obstacle!r}") from None
        if self.radius <= 0 or self.amplitude < 0 or self.period <= 0:
            raise UserError("libero_spatial: [options.obstacle] needs radius > 0, amplitude >= 0, period > 0")
        self.render_obstacle = bool(render_obstacle)
        self.tasks: tuple[TaskInfo, ...] = spatial_tasks()
        self.worlds: dict[int, LiberoSim] = {}  # built on first use, 1-4 s each here; the KEPT_WORLDS last used
        self.cameras: dict[int, cameras.LiberoCameras] = {}
        self.info = self.tasks[0]
        super().__init__("libero_spatial", None, ObstaclePath(self.radius, PARKED), horizon)

    def path_of(self, scene: Scene) -> ObstaclePath:
        """The sweep across the task's nominal carry (scenes.py), through its midpoint at the nominal step."""
        return sweep_path(scene.init_state[3:9], self.radius, self.amplitude, self.period)

    def reset(self, scene: Scene, constraints_on: bool = True) -> None:
        task, init = int(scene.init_state[0]), int(scene.init_state[1])
        if not (0 <= task < len(self.tasks) and 0 <= init < 50):
            raise UserError(f"libero_spatial: scene {scene.index} names task {task}, initial state {init}")
        self._enter(task)
        self.path = self.path_of(scene)
        self.sim.reset(init, self.path.at(0))
        self._start(constraints_on)

    def restore(self, state: np.ndarray) -> None:
        """A stored demonstration row (the task's index, the MuJoCo state, and from `demos --sweep` the
        sphere's centre, NaN in an episode without it) in its task's world, so `observation()` renders what the
        policy saw there. Where this suite draws the sphere, it is drawn at the stored centre, or for a row
        without one placed as a distractor (`distractor_centre`), so that a policy can be taught to ignore it
        in its images (train --also-frames); elsewhere it is parked out of sight."""
        self._enter(int(state[0]))
        self.t = 0
        self.sim.move_obstacle(np.asarray(PARKED))
        size = len(self.sim.get_state())
        self.sim.restore(np.asarray(state[1:1 + size], dtype=np.float64))
        self.sim.refresh_observation()
        stored = np.asarray(state[1 + size:1 + size + 3], dtype=np.float64)
        if not self.render_obstacle:
            centre = np.asarray(PARKED)
        elif len(stored) == 3 and np.isfinite(stored).all():
            centre = stored
        else:
            centre = distractor_centre(state, self.sim.eef_pos, self.radius)
        self.path = ObstaclePath(self.radius, tuple(float(v) for v in centre))

    def render_group(self, state: np.ndarray) -> int:
        """Which world a stored row renders in (the demo-frame cache groups its work by it)."""
        return int(state[0])

    def _enter(self, task: int) -> None:
        """Make `task`'s world the current one (built on first use)."""
        self.info = self.tasks[task]
        self.sim = _recent(self.worlds, task, lambda: LiberoSim(self.info, self.radius, rendered=False))

    def observation(self) -> Observation:
        if not self.images:
            return {"state": self.sim.observation(), "instruction": self.info.instruction}
        view = _recent(self.cameras, self.info.index,
                       lambda: cameras.LiberoCameras(self.info, self.radius, self.render_obstacle))
        return view.observe(self.sim.get_state(), self.path.at(self.t))

    @property
    def constraints(self) -> list[Any]:
        if not self.constraints_on:
            return []
        future = self.path.at(np.arange(self.t + 1, self.t + 1 + self.lookahead))
        return [SphereKeepOut(torch.as_tensor(future, dtype=torch.float32), self.radius, POINTS)]

    def _features(self, pos_model: rollout.EefRollout, rot_model: rollout.EefRollout) -> Features:
        return self._gripper_and_object(pos_model, rot_model, self.sim.pos(BOWL), self.sim.grasped())

    def step(self, action: np.ndarray) -> StepOutcome:
        centre = self._execute(action)
        return self._sphere_outcome(centre, self._true_gripper_and_object(self.sim.pos(BOWL)), self.radius)


def distractor_centre(state: np.ndarray, grip: np.ndarray, radius: float) -> np.ndarray:
    """Where a demonstration row's distractor sphere is drawn: a point of the box DISTRACTOR_BOX around the
    grip site, at least DISTRACTOR_CLEARANCE from it beyond the radius (it never hides the wrist camera),
    drawn from the row itself, so the same row always gets the same sphere whatever the worker order."""
    rng = np.random.default_rng(derive_seed("libero_spatial-distractor",
                                            hashlib.sha256(np.ascontiguousarray(state).tobytes()).hexdigest()))
    low, high = np.asarray(DISTRACTOR_BOX[0]), np.asarray(DISTRACTOR_BOX[1])
    while True:
        offset = rng.uniform(low, high)
        if np.linalg.norm(offset) >= radius + DISTRACTOR_CLEARANCE:
            return np.asarray(grip, dtype=np.float64) + offset


def _recent(store: dict[int, Any], key: int, build: Any) -> Any:
    """store[key], built on first use; the store keeps the KEPT_WORLDS most recently used, dropping the oldest."""
    if key in store:
        store[key] = store.pop(key)  # now the most recent
    else:
        while len(store) >= KEPT_WORLDS:
            dropped = store.pop(next(iter(store)))
            if callable(getattr(dropped, "close", None)):
                dropped.close()  # a camera world's renderers
            del dropped
            gc.collect()  # robosuite's environments hold reference cycles: without this a dropped world stays
        store[key] = build()
    return store[key]
