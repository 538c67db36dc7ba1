"""Can's image observation in robomimic's convention: agentview and eye-in-hand at 84x84 beside the
proprioceptive state (eef position, quaternion xyzw, gripper finger positions).

Observations are a function of the simulator state alone, rendered in a world of their own set to that
state: robosuite's data after a control step holds kinematics from before its last integration substep,
and refreshing them in the live world would change what its controller reads next. So the frames an
episode sees and the frames rendered from a demonstration's stored states are the same function (pixel
for pixel), and the state runs are untouched. The obstacle sphere is in geom group 5, which these
cameras never draw; robosuite's collision geoms (group 0) are hidden as its own renderer hides them.
Shadows, reflections, the skybox and multisampling are off: Mesa's software renderer takes about 270 ms
per pair of frames with them and about 50 ms without (docs/tasks/can.md).
"""

from __future__ import annotations

import os

import numpy as np

from inspo_bench.core.features import Feature, Observation
from inspo_bench.tasks.arm.view import policy_frame, policy_renderers
from inspo_bench.tasks.can.sim import CanSim

CAMERAS = ("agentview", "robot0_eye_in_hand")
SIZE = 84
PROPRIO = (("robot0_eef_pos", 3), ("robot0_eef_quat", 4), ("robot0_gripper_qpos", 2))
FEATURES = (*(Feature(f"{camera}_image", "image", (SIZE, SIZE, 3)) for camera in CAMERAS),
            *(Feature(name, "state", (dim,)) for name, dim in PROPRIO))


class CanCameras:
    """A second Can world that renders the policy's observation of any simulator state."""

    def __init__(self) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        self.sim = CanSim()
        self.renderers = policy_renderers(self.sim.env.sim.model._model)

    def observe(self, state: np.ndarray) -> Observation:
        """The observation of `state` (a flattened MuJoCo state; the obstacle's mocap pose is not part of it)."""
        self.sim.restore(state)
        self.sim.refresh_observation()
        return {**{f"{camera}_image": self.render(camera) for camera in CAMERAS},
                **{name: np.asarray(self.sim.obs[name], dtype=np.float32) for name, _ in PROPRIO}}

    def render(self, camera: str, groups: dict[int, int] | None = None) -> np.ndarray:
        return policy_frame(self.renderers, self.sim.env.sim.data._data, camera, SIZE, groups)
