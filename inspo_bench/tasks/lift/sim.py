"""robosuite's Lift with the obstacle sphere (tasks/arm/sim.py) and its cube.

Observations follow robomimic's low-dim Lift convention: robot0_eef_pos (3), robot0_eef_quat (4, xyzw),
robot0_gripper_qpos (2), object (10: cube pos, cube quat, gripper-to-cube pos) = 19 numbers. The
environment is seeded (0), so the cube's size, which robosuite draws when it builds the model, is the
same in every process.
"""

from __future__ import annotations

import numpy as np

from inspo_bench.tasks.arm.sim import ArmSim, make_env

OBS_DIM = 19
TABLE_TOP = 0.8  # m: robosuite's table_offset height
LIFTED_Z = TABLE_TOP + 0.10 + 0.02  # m: the cube's centre when its bottom face is 10 cm above the table
HOLD_STEPS = 10  # consecutive steps held grasped at or above LIFTED_Z (0.5 s): success


class LiftSim(ArmSim):
    def __init__(self, obstacle_radius: float) -> None:
        super().__init__(make_env("lift.Lift", obstacle_radius=obstacle_radius, seed=0))
        self._cube_body = self.env.cube_body_id
        self.held = 0

    def reset(self, cube_xy: tuple[float, float], cube_yaw: float, obstacle_pos: np.ndarray) -> None:
        self.place(self.env.cube.joints[0], cube_xy, cube_yaw, obstacle_pos)
        self.held = 0

    def step(self, action: np.ndarray) -> None:
        super().step(action)
        self.held = self.held + 1 if self.cube_pos[2] >= LIFTED_Z and self.grasped() else 0

    def success(self) -> bool:
        """The block held grasped with its bottom 10 cm above the table for HOLD_STEPS steps running
        (robosuite's own test, 4 cm and not held, passes while a block is still being pushed around)."""
        return self.held >= HOLD_STEPS

    @property
    def cube_pos(self) -> np.ndarray:
        return self.body_pos(self._cube_body)

    @property
    def cube_yaw(self) -> float:
        return self.body_yaw(self._cube_body)

    def grasped(self) -> bool:
        return self.grasping(self.env.cube)
