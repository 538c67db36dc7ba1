"""robosuite's PickPlaceCan (Panda, OSC_POSE through the BASIC composite controller, 20 Hz) plus a moving
obstacle: a visual-only mocap sphere (no collisions, geom group 5, which policy cameras never draw).

Observations follow robomimic's low-dim Can convention without depending on robomimic:
robot0_eef_pos (3), robot0_eef_quat (4, xyzw), robot0_gripper_qpos (2), object (14: can pos, can quat,
can-to-eef pos, can-to-eef quat) = 23 numbers.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
from typing import Any

import numpy as np

OBS_DIM = 23
ACTION_DIM = 7  # dx dy dz (0.05 m per unit), drx dry drz (0.5 rad per unit), gripper (-1 open, +1 close)
CONTROL_HZ = 20
OBSTACLE_GROUP = 5
POS_SCALE, ROT_SCALE = 0.05, 0.5


def _quiet_robosuite() -> None:
    """robosuite logs controller warnings for absent robot parts at every construction."""
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    for name in list(logging.root.manager.loggerDict):
        if name.startswith("robosuite"):
            logging.getLogger(name).setLevel(logging.ERROR)


def _limit_blas_threads() -> None:
    """MuJoCo's controller maths is many tiny numpy products: BLAS threads only add overhead (6x here)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _make_env() -> Any:
    import xml.etree.ElementTree as ET

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        import robosuite
        from robosuite.controllers import load_composite_controller_config
        from robosuite.environments.manipulation.pick_place import PickPlaceCan
    _quiet_robosuite()

    class PickPlaceCanWithObstacle(PickPlaceCan):
        def _load_model(self) -> None:
            super()._load_model()
            body = ET.SubElement(self.model.worldbody, "body", name="obstacle", mocap="true", pos="0 0 -1")
            ET.SubElement(body, "geom", name="obstacle_geom", type="sphere", size="0.05", contype="0",
                          conaffinity="0", group=str(OBSTACLE_GROUP), rgba="1 0.2 0.2 0.5")

    del robosuite
    return PickPlaceCanWithObstacle(
        robots="Panda", controller_configs=load_composite_controller_config(controller="BASIC"),
        has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, control_freq=CONTROL_HZ,
        horizon=100_000, ignore_done=True, hard_reset=False, initialization_noise=None, reward_shaping=False)


class CanSim:
    """Reset to a can pose, step delta actions, read the robomimic observation and the true geometry."""

    def __init__(self) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")  # only matters if a camera is ever asked for
        _limit_blas_threads()
        self.env = _make_env()
        self.env.reset()
        self._initial_state = self.env.sim.get_state().flatten()
        self._mocap = self.env.sim.model.body_mocapid[self.env.sim.model.body_name2id("obstacle")]
        self._can_body = self.env.obj_body_id["Can"]
        self._can_joint = self.env.objects[self.env.object_id].joints[0]
        self.obs: dict[str, np.ndarray] = {}

    def reset(self, can_xy: tuple[float, float], can_yaw: float, obstacle_pos: np.ndarray) -> None:
        self.obs = self.env.reset()
        self._forget_previous_episode()
        qpos = self.env.sim.data.get_joint_qpos(self._can_joint).copy()
        half = can_yaw / 2
        qpos[:2] = can_xy
        qpos[3:7] = (np.cos(half), 0.0, 0.0, np.sin(half))  # MuJoCo quaternions are wxyz
        self.env.sim.data.set_joint_qpos(self._can_joint, qpos)
        self.env.sim.data.set_joint_qvel(self._can_joint, np.zeros(6))
        self.move_obstacle(obstacle_pos)
        self.env.sim.forward()
        # robosuite's observables share a cache (e.g. the eef pose the can-to-eef terms are computed from):
        # clear it, or the first observation mixes in the previous episode's final state.
        self.env._obs_cache = {}
        self.obs = self.env._get_observations(force_update=True)

    def _forget_previous_episode(self) -> None:
        """A soft reset keeps state of the previous episode (the gripper integrates its commands in
        current_action; MuJoCo warm-starts its solver): restore the first reset's simulator state, clear
        the warm start, re-anchor the controllers and open the gripper, so a trial never depends on
        which trial the worker played before it."""
        sim = self.env.sim
        sim.set_state_from_flattened(self._initial_state)
        sim.data.qacc_warmstart[:] = 0.0
        sim.forward()
        robot = self.env.robots[0]
        for part in robot.composite_controller.part_controllers.values():
            part.update(force=True)
            part.reset_goal()
        for gripper in robot.gripper.values():
            gripper.current_action = np.zeros_like(gripper.current_action)
            for _ in range(20):
                gripper.format_action(np.array([-1.0]))

    def move_obstacle(self, pos: np.ndarray) -> None:
        self.env.sim.data.mocap_pos[self._mocap] = pos

    def step(self, action: np.ndarray) -> None:
        self.obs, _, _, _ = self.env.step(np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0))

    def observation(self) -> np.ndarray:
        o = self.obs
        return np.concatenate([o["robot0_eef_pos"], o["robot0_eef_quat"], o["robot0_gripper_qpos"],
                               o["object-state"]]).astype(np.float32)

    @property
    def eef_pos(self) -> np.ndarray:
        return np.array(self.obs["robot0_eef_pos"], dtype=np.float64)

    @property
    def eef_quat(self) -> np.ndarray:
        """xyzw, as robosuite reports it."""
        return np.array(self.obs["robot0_eef_quat"], dtype=np.float64)

    @property
    def can_pos(self) -> np.ndarray:
        return np.array(self.env.sim.data.body_xpos[self._can_body], dtype=np.float64)

    @property
    def can_axis(self) -> np.ndarray:
        """The can's symmetry axis in the world (its body z axis)."""
        return np.array(self.env.sim.data.body_xmat[self._can_body].reshape(3, 3)[:, 2], dtype=np.float64)

    def grasped(self) -> bool:
        env = self.env
        return bool(env._check_grasp(gripper=env.robots[0].gripper, object_geoms=env.objects[env.object_id]))

    def success(self) -> bool:
        return bool(self.env._check_success())

    def get_state(self) -> np.ndarray:
        return np.array(self.env.sim.get_state().flatten(), dtype=np.float64)
