"""LIBERO's image observation: agentview and eye-in-hand at 128x128 beside the proprioceptive state (eef
position, quaternion xyzw, gripper finger positions) and the task's instruction.

As for Can (tasks/can/cameras.py), frames are rendered in a second world of the same task set to the live
state, so an episode's frames and those rendered from a demonstration's stored states are one function of
the state. Multisampling, shadows, reflections and the skybox are off: Mesa's software renderer is the
cost here (docs/tasks/libero_spatial.md). Whether the obstacle is drawn is its geom group, fixed when the
world is built (sim.py).
"""

from __future__ import annotations

import numpy as np

from inspo_bench.core.features import Feature, Observation
from inspo_bench.tasks.arm.view import policy_frame, policy_renderers
from inspo_bench.tasks.libero_spatial.libero import TaskInfo
from inspo_bench.tasks.libero_spatial.sim import LiberoSim

CAMERAS = ("agentview", "robot0_eye_in_hand")
SIZE = 128
PROPRIO = (("robot0_eef_pos", 3), ("robot0_eef_quat", 4), ("robot0_gripper_qpos", 2))
FEATURES = (*(Feature(f"{camera}_image", "image", (SIZE, SIZE, 3)) for camera in CAMERAS),
            *(Feature(name, "state", (dim,)) for name, dim in PROPRIO), Feature("instruction", "language"))


class LiberoCameras:
    """A second world of one task that renders the policy's observation of any simulator state."""

    def __init__(self, task: TaskInfo, obstacle_radius: float, rendered: bool) -> None:
        self.task = task
        self.sim = LiberoSim(task, obstacle_radius, rendered)
        self.renderers = policy_renderers(self.sim.env.sim.model._model)

    def observe(self, state: np.ndarray, obstacle_pos: np.ndarray) -> Observation:
        """The observation of `state` (a flattened MuJoCo state) with the obstacle at `obstacle_pos` (its
        mocap pose is not part of the state)."""
        self.sim.move_obstacle(obstacle_pos)
        self.sim.restore(state)
        self.sim.refresh_observation()
        return {**{f"{camera}_image": self.render(camera) for camera in CAMERAS},
                **{name: np.asarray(self.sim.obs[name], dtype=np.float32) for name, _ in PROPRIO},
                "instruction": self.task.instruction}

    def close(self) -> None:
        """Free the renderers (a process that drops this world gets their memory back)."""
        self.renderers.close()

    def render(self, camera: str, groups: dict[int, int] | None = None) -> np.ndarray:
        return policy_frame(self.renderers, self.sim.env.sim.data._data, camera, SIZE, groups)
