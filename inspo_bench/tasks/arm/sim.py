"""A robosuite manipulation environment (Panda, OSC_POSE through the BASIC composite controller, 20 Hz) plus
a deployment-time obstacle: a visual-only mocap sphere (no collisions, geom group 5, which policy cameras
never draw). `ArmSim` resets it so that a trial never depends on the one played before it, steps delta
actions and reads the end effector; each task adds its object and its observation.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
from typing import Any

import numpy as np

CONTROL_HZ = 20
OBSTACLE_GROUP = 5
POS_SCALE, ROT_SCALE = 0.05, 0.5  # OSC_POSE: metres and radians per unit of a delta action
FINGERTIPS = ("gripper0_right_finger_joint1_tip", "gripper0_right_finger_joint2_tip")  # the Panda gripper's


def quiet_robosuite() -> None:
    """robosuite logs controller warnings for absent robot parts at every construction."""
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    for name in list(logging.root.manager.loggerDict):
        if name.startswith("robosuite"):
            logging.getLogger(name).setLevel(logging.ERROR)


def limit_blas_threads() -> None:
    """MuJoCo's controller maths is many tiny numpy products: BLAS threads only add overhead (6x here)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def add_obstacle(worldbody: Any, radius: float, group: int = OBSTACLE_GROUP, rgba: str = "1 0.2 0.2 0.5") -> None:
    """Append the obstacle: a mocap sphere (no joint, so stored states still load) with collisions off."""
    import xml.etree.ElementTree as ET

    body = ET.SubElement(worldbody, "body", name="obstacle", mocap="true", pos="0 0 -1")
    ET.SubElement(body, "geom", name="obstacle_geom", type="sphere", size=str(radius), contype="0",
                  conaffinity="0", group=str(group), rgba=rgba)


def make_env(env_class: str, obstacle_radius: float = 0.05, **options: Any) -> Any:
    """robosuite's `env_class` (a name in robosuite.environments.manipulation) with the obstacle sphere added."""
    import importlib

    os.environ.setdefault("MUJOCO_GL", "egl")  # only matters if a camera is ever asked for
    limit_blas_threads()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        from robosuite.controllers import load_composite_controller_config

        module, name = env_class.rsplit(".", 1)
        base = getattr(importlib.import_module(f"robosuite.environments.manipulation.{module}"), name)
    quiet_robosuite()

    class WithObstacle(base):  # type: ignore[misc, valid-type]
        def _load_model(self) -> None:
            super()._load_model()
            add_obstacle(self.model.worldbody, obstacle_radius)

    return WithObstacle(
        robots="Panda", controller_configs=load_composite_controller_config(controller="BASIC"),
        has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, control_freq=CONTROL_HZ,
        horizon=100_000, ignore_done=True, hard_reset=False, initialization_noise=None, reward_shaping=False,
        **options)


class ArmSim:
    """Reset with an object pose, step delta actions, read the end effector and the true geometry."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.env.reset()
        self._initial_state = self.env.sim.get_state().flatten()
        model = self.env.sim.model
        self._mocap = model.body_mocapid[model.body_name2id("obstacle")]
        self._tips = [model.body_name2id(name) for name in FINGERTIPS]
        self.obs: dict[str, np.ndarray] = {}

    def place(self, joint: str, xy: tuple[float, float], yaw: float, obstacle_pos: np.ndarray) -> None:
        """A fresh trial: the object's free joint at (x, y, its resting height) turned by yaw about z."""
        self.obs = self.env.reset()
        self.start_from(self._initial_state)
        qpos = self.env.sim.data.get_joint_qpos(joint).copy()
        half = yaw / 2
        qpos[:2] = xy
        qpos[3:7] = (np.cos(half), 0.0, 0.0, np.sin(half))  # MuJoCo quaternions are wxyz
        self.env.sim.data.set_joint_qpos(joint, qpos)
        self.env.sim.data.set_joint_qvel(joint, np.zeros(6))
        self.move_obstacle(obstacle_pos)
        self.env.sim.forward()
        self.refresh_observation()

    def refresh_observation(self) -> None:
        """Read robosuite's observables afresh from the current (forwarded) state. They share a cache (e.g.
        the eef pose the object-to-eef terms are computed from): clear it, or the observation mixes in the
        state it was last filled from."""
        self.env._obs_cache = {}
        self.obs = self.env._get_observations(force_update=True)

    def observation(self) -> np.ndarray:
        """robomimic's low-dim observation: eef position (3), quaternion (4, xyzw), gripper qpos (2), then the
        environment's object state."""
        o = self.obs
        return np.concatenate([o["robot0_eef_pos"], o["robot0_eef_quat"], o["robot0_gripper_qpos"],
                               o["object-state"]]).astype(np.float32)

    def start_from(self, state: np.ndarray) -> None:
        """Begin an episode at a flattened simulator state, forgetting the previous one: a soft reset keeps
        some of it (the gripper integrates its commands in current_action; MuJoCo warm-starts its solver),
        so restore the state, clear the warm start, re-anchor the controllers and open the gripper."""
        sim = self.env.sim
        sim.set_state_from_flattened(state)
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

    @property
    def eef_pos(self) -> np.ndarray:
        return np.array(self.obs["robot0_eef_pos"], dtype=np.float64)

    @property
    def eef_quat(self) -> np.ndarray:
        """xyzw, as robosuite reports it."""
        return np.array(self.obs["robot0_eef_quat"], dtype=np.float64)

    def body_pos(self, body: int) -> np.ndarray:
        return np.array(self.env.sim.data.body_xpos[body], dtype=np.float64)

    def body_axis(self, body: int) -> np.ndarray:
        """The body's z axis in the world."""
        return np.array(self.env.sim.data.body_xmat[body].reshape(3, 3)[:, 2], dtype=np.float64)

    def body_yaw(self, body: int) -> float:
        """The body's heading about the world's z axis (rad), from its x axis."""
        x_axis = self.env.sim.data.body_xmat[body].reshape(3, 3)[:, 0]
        return float(np.arctan2(x_axis[1], x_axis[0]))

    @property
    def fingertips(self) -> np.ndarray:
        """(2, 3): the two fingertips' positions."""
        return np.stack([self.body_pos(b) for b in self._tips])

    def guarded_points(self, object_pos: np.ndarray) -> np.ndarray:
        """(4, 3): the points an obstacle constraint guards, in the features' order: eef, object, fingertips."""
        return np.vstack([self.eef_pos, object_pos, self.fingertips])

    def grasping(self, object_geoms: Any) -> bool:
        return bool(self.env._check_grasp(gripper=self.env.robots[0].gripper, object_geoms=object_geoms))

    def success(self) -> bool:
        return bool(self.env._check_success())

    def get_state(self) -> np.ndarray:
        return np.array(self.env.sim.get_state().flatten(), dtype=np.float64)

    def restore(self, state: np.ndarray) -> None:
        """Put the world in a stored state (a flattened MuJoCo state), e.g. to render a demonstration's step."""
        self.env.sim.set_state_from_flattened(state)
        self.env.sim.forward()
