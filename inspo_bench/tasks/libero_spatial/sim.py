"""A LIBERO-Spatial scene in robosuite 1.5 (MountedPanda, OSC_POSE, 20 Hz) with the deployment-time obstacle,
a visual-only mocap sphere (no collisions) in geom group 5, which no camera draws, or in group 1 (drawn with
the scene) when the suite renders it into the policy's images.

LIBERO places its fixtures (cabinet, stove, ...) by sampling numpy's global generator at every reset; the
official initial states hold only joint positions and velocities. So a scene is built once per task and
reset once with that generator seeded, and every trial after that only loads an initial state: the
fixtures stand in the same place in every process, and which trial ran before never matters.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from typing import Any

import numpy as np

from inspo_bench.tasks.arm.sim import (
    CONTROL_HZ,
    OBSTACLE_GROUP,
    ArmSim,
    add_obstacle,
    limit_blas_threads,
    quiet_robosuite,
)
from inspo_bench.tasks.libero_spatial.libero import TaskInfo, libero

RENDERED_GROUP = 1  # robosuite's visual geoms: drawn by every camera
SETTLE_STEPS = 10  # no-op steps after loading an initial state (its objects start a few cm above their support)
PLACEMENT_SEED = 0
BOWL, OTHER_BOWL, PLATE = "akita_black_bowl_1", "akita_black_bowl_2", "plate_1"  # the same in all 10 tasks
GRIPPER = 6  # the action's gripper entry: the closing level to go to, -1 open, 1 closed
OPEN, CLOSE = -1.0, 1.0  # gripper closing levels
NARROW = 0.2  # the approach's level: fingertips about 2.3 cm either side, not 4.7 (6 of robosuite's steps)
GRIPPER_LEVELS = (OPEN, NARROW, CLOSE)


def make_env(task: TaskInfo, obstacle_radius: float, rendered: bool) -> Any:
    """The task's robosuite environment (LIBERO's problem class) with the obstacle sphere appended."""
    libero()
    limit_blas_threads()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        from libero.libero.envs import bddl_base_domain
        from libero.libero.envs.bddl_utils import get_problem_info
        from robosuite import load_composite_controller_config

        base = bddl_base_domain.TASK_MAPPING[get_problem_info(str(task.bddl))["problem_name"]]
        config = load_composite_controller_config(controller=None, robot="Panda")
    quiet_robosuite()
    for part in config.get("body_parts", {}).values():
        part["type"] = "OSC_POSE"
    group = RENDERED_GROUP if rendered else OBSTACLE_GROUP

    def _load_model(self: Any) -> None:
        base._load_model(self)
        add_obstacle(self.model.worldbody, obstacle_radius, group, rgba="0.9 0.15 0.15 1")  # opaque where drawn

    # The problem class checks its own name against the problem file's, so the subclass keeps it.
    with_obstacle = type(base.__name__, (base,), {"_load_model": _load_model})
    with contextlib.redirect_stdout(io.StringIO()):
        return with_obstacle(
            str(task.bddl), robots=["Panda"], controller_configs=config, has_renderer=False,
            has_offscreen_renderer=False, use_camera_obs=False, camera_names=[], control_freq=CONTROL_HZ,
            horizon=100_000, ignore_done=True, hard_reset=False, initialization_noise=None)


@contextlib.contextmanager
def seeded_placements(seed: int) -> Iterator[None]:
    """LIBERO's placement samplers draw from numpy's global generator: seed it for the reset that places
    the fixtures, then give the caller's generator back its state."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(saved)


def gripper_command(action: np.ndarray, level: float, speed: float) -> np.ndarray:
    """The action with its gripper entry, a target closing level, turned into the step robosuite takes: close
    (1) or open (-1) toward the target, or hold (0) within half a step of it. The target is the nearest of
    GRIPPER_LEVELS, the only ones the expert commands.

    robosuite moves the Panda's fingers by the sign of the gripper entry, `speed` of the level per step at
    any value off zero, so that entry commands a velocity whose errors add up: a learned policy's few
    closing steps too many shut the fingers before the bowl, and from there it acted as if it carried it.
    As a target level its errors stay as small as they are; snapped to a level they vanish, where a target
    of 0.8 during the carry (a policy's error, or a steered chunk's) would open the fingers a step and drop
    the bowl. Every step of a LIBERO arm sends it (expert, rehearsal and policy alike)."""
    command = np.array(action, dtype=np.float64)
    given = float(command[GRIPPER])
    if not np.isfinite(given):
        command[GRIPPER] = 0.0
        return command
    gap = min(GRIPPER_LEVELS, key=lambda target: abs(target - given)) - level
    command[GRIPPER] = 0.0 if abs(gap) <= speed / 2 else np.sign(gap)
    return command


class LiberoSim(ArmSim):
    """One LIBERO-Spatial task: load an official initial state, step, read the eef, bowls and plate."""

    def __init__(self, task: TaskInfo, obstacle_radius: float, rendered: bool) -> None:
        self.task = task
        with seeded_placements(PLACEMENT_SEED):
            super().__init__(make_env(task, obstacle_radius, rendered))
        self.bodies = {name: self.env.obj_body_id[name] for name in (BOWL, OTHER_BOWL, PLATE)}
        self.init_states = task.init_states()
        self._trial = (0, np.zeros(3))

    @property
    def gripper(self) -> Any:
        """The Panda's gripper model: its `current_action[-1]` is the closing level, `speed` a step's change."""
        return next(iter(self.env.robots[0].gripper.values()))

    def step(self, action: np.ndarray) -> None:
        super().step(gripper_command(action, float(self.gripper.current_action[-1]), float(self.gripper.speed)))

    def reset(self, init: int, obstacle_pos: np.ndarray) -> None:
        """A fresh trial from the task's official initial state `init`, settled with the gripper open."""
        self._trial = (init, np.array(obstacle_pos, dtype=np.float64))
        self.start_from(self.init_states[init])
        self._restart_clocks()
        self.move_obstacle(obstacle_pos)
        self.env.sim.forward()
        self.refresh_observation()
        for _ in range(SETTLE_STEPS):
            self.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))

    def _restart_clocks(self) -> None:
        """robosuite's observables sample on their own timers, which a reset leaves running (and a float
        remainder of them decides at which substep a value is read): without the environment's own reset,
        restart them, or a trial's observations depend on how long the trials before it ran."""
        for observable in self.env._observables.values():
            observable.reset()
            observable._sampled = False
        self.env.timestep, self.env.cur_time = 0, 0.0

    def replay_reset(self) -> None:
        """The last reset again, to the same state (an expert's rehearsal undone)."""
        self.reset(*self._trial)

    def pos(self, name: str) -> np.ndarray:
        """A bowl's or the plate's position (its root body)."""
        return self.body_pos(self.bodies[name])

    def grasped(self) -> bool:
        return self.grasping(self.env.objects_dict[BOWL])
