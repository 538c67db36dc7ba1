"""robosuite's PickPlaceCan with the moving obstacle (tasks/arm/sim.py).

Observations follow robomimic's low-dim Can convention without depending on robomimic:
robot0_eef_pos (3), robot0_eef_quat (4, xyzw), robot0_gripper_qpos (2), object (14: can pos, can quat,
can-to-eef pos, can-to-eef quat) = 23 numbers.
"""

from __future__ import annotations

import numpy as np

from inspo_bench.tasks.arm.sim import ArmSim, make_env

OBS_DIM = 23
ACTION_DIM = 7  # dx dy dz (0.05 m per unit), drx dry drz (0.5 rad per unit), gripper (-1 open, +1 close)


class CanSim(ArmSim):
    """The arm simulator with the can as its object."""

    def __init__(self) -> None:
        super().__init__(make_env("pick_place.PickPlaceCan"))
        self._can_body = self.env.obj_body_id["Can"]
        self._can_joint = self.env.objects[self.env.object_id].joints[0]

    def reset(self, can_xy: tuple[float, float], can_yaw: float, obstacle_pos: np.ndarray) -> None:
        self.place(self._can_joint, can_xy, can_yaw, obstacle_pos)

    @property
    def can_pos(self) -> np.ndarray:
        return self.body_pos(self._can_body)

    @property
    def can_axis(self) -> np.ndarray:
        """The can's symmetry axis in the world (its body z axis)."""
        return self.body_axis(self._can_body)

    def grasped(self) -> bool:
        return self.grasping(self.env.objects[self.env.object_id])
