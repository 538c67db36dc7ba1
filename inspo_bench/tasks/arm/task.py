"""What a robosuite task's runner side shares: the rollout models of the end effector, the motion memory
they start from, the obstacle moved along its path before each step, and the optional task methods
(holding chunk, waypoints, probe actions, debug frame, restore). A task adds its observation, its
constraints and `_features`, the constrained features of a chunk given the predicted eef path."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from inspo_bench.core.task import StepOutcome
from inspo_bench.tasks.arm import rollout
from inspo_bench.tasks.arm.obstacle import ObstaclePath
from inspo_bench.tasks.arm.sim import POS_SCALE, ROT_SCALE, ArmSim
from inspo_bench.tasks.arm.view import ArmView

Features = Callable[[torch.Tensor], torch.Tensor]
EVASIVE_SPEEDS = (0.3, 0.6, 1.0)  # action units (0.05 m per unit and step) of an evasive chunk


class ArmTask:
    action_dim = 7  # dx dy dz (0.05 m per unit), drx dry drz (0.5 rad per unit), gripper (-1 open, +1 close)
    action_low, action_high = -1.0, 1.0

    sim: ArmSim  # a task with one world per scene (LIBERO) sets it at each reset

    def __init__(self, name: str, sim: ArmSim | None, path: ObstaclePath, horizon: int) -> None:
        if sim is not None:
            self.sim = sim
        self.path, self.horizon = path, horizon
        # How far the models and the obstacle's predicted path reach: a chunk and a continuation after it
        # (INSPO's terminal check). A shorter chunk reads the first rows, the same numbers as before.
        self.lookahead = 2 * horizon
        self.view: ArmView | None = None  # made on the first debug frame
        coeffs = rollout.load(name)
        self.pos_model = rollout.EefRollout(coeffs.pos_alpha, coeffs.pos_beta, POS_SCALE, self.lookahead)
        self.rot_model = rollout.EefRollout(coeffs.rot_alpha, coeffs.rot_beta, ROT_SCALE, self.lookahead)
        # The commanded poses themselves (each step's goal is the pose plus the scaled delta): a plain sum.
        self.exact_pos = rollout.EefRollout(1.0, 0.0, POS_SCALE, self.lookahead)
        self.exact_rot = rollout.EefRollout(1.0, 0.0, ROT_SCALE, self.lookahead)
        self.constraints_on = True
        self.gripper = -1.0  # the last gripper command (open)
        self.t = 0
        self.last_pos = np.zeros(3)
        self.last_rot = np.zeros(3)

    def _start(self, constraints_on: bool) -> None:
        """Forget the previous episode's motion (call right after the simulator's reset)."""
        self.t = 0
        self.constraints_on = constraints_on
        self.last_pos, self.last_rot = np.zeros(3), np.zeros(3)
        self.gripper = -1.0

    def restore(self, state: np.ndarray) -> None:
        """Put the world in a stored demonstration state (a flattened MuJoCo state) to render it."""
        self.sim.restore(state)

    def probe_actions(self, rng: np.random.Generator, steps: int) -> np.ndarray:
        """Gentle position and rotation deltas with the gripper open, as an approach would command."""
        chunk = np.zeros((steps, self.action_dim))
        chunk[:, :3] = rng.uniform(-0.5, 0.5, size=3)
        chunk[:, 3:6] = rng.uniform(-0.1, 0.1, size=(steps, 3))
        chunk[:, 6] = -1.0
        return chunk

    def predictor(self) -> Features:
        """Chunks (B, T, 7) -> the task's constrained features (B, T, 1, F), by the fitted OSC model."""
        return self._features(self.pos_model, self.rot_model)

    def waypoints(self) -> Features:
        """The same features if every commanded delta were reached exactly (the paper's projection target)."""
        return self._features(self.exact_pos, self.exact_rot)

    def _features(self, pos_model: rollout.EefRollout, rot_model: rollout.EefRollout) -> Features:
        raise NotImplementedError

    def _gripper_and_object(self, pos_model: rollout.EefRollout, rot_model: rollout.EefRollout,
                            object_pos: np.ndarray, carried: bool) -> Features:
        """Chunks (B, T, 7) -> (B, T, 1, 12): predicted eef, object (carried with the eef if grasped now, else
        where it is) and fingertip positions (the eef plus their offset now, turned with the wrist)."""
        paths = self._paths(pos_model, rot_model)
        eef0 = torch.as_tensor(self.sim.eef_pos, dtype=torch.float32)
        object0 = torch.as_tensor(object_pos, dtype=torch.float32)
        tips0 = torch.as_tensor(self.sim.fingertips - self.sim.eef_pos, dtype=torch.float32)  # (2, 3)
        carried = bool(carried)  # a Python bool: a compiled planner branches on it, not on a numpy one

        def predict(actions: torch.Tensor) -> torch.Tensor:
            actions = actions.clamp(self.action_low, self.action_high)  # as step() sends them to the arm
            eef, obj, tips = (v.to(actions) for v in (eef0, object0, tips0))
            eef_path, turn = paths(actions)
            object_path = obj + (eef_path - eef) if carried else obj.expand_as(eef_path)
            tip_paths = [eef_path + rollout.rotate(tip, turn) for tip in tips]
            return torch.cat([eef_path, object_path, *tip_paths], dim=-1)[..., None, :]

        return predict

    def _true_gripper_and_object(self, object_pos: np.ndarray) -> np.ndarray:
        """(1, 12) like one step of `_gripper_and_object`: eef, object and fingertip positions now."""
        return self.sim.guarded_points(object_pos).reshape(1, -1)

    def _sphere_outcome(self, centre: np.ndarray, features: np.ndarray, radius: float) -> StepOutcome:
        """The step's outcome where the sphere is the only judged constraint: `features` (1, 3P) the guarded
        points now (`_true_gripper_and_object`), overlapping when the nearest is within `radius` of `centre`."""
        nearest = float(np.linalg.norm(features.reshape(-1, 3) - centre, axis=1).min())
        overlap = nearest < radius
        success = self.sim.success()
        return StepOutcome(task_score=100.0 * success, success=success, violated=overlap and self.constraints_on,
                           overlap=overlap, violation=max(radius - nearest, 0.0), features=features)

    def debug_frame(self, size: int, planned: np.ndarray | None, executed: np.ndarray) -> np.ndarray:
        """The front camera with the obstacle sphere shown and the eef's executed and planned paths."""
        if self.view is None:
            self.view = ArmView()
        return self.view.frame(self.sim.env, size, planned, executed)

    def holding_chunk(self, steps: int) -> np.ndarray:
        """Zero position and rotation deltas, the gripper as last commanded: stay (and keep the object held)."""
        chunk = np.zeros((steps, self.action_dim))
        chunk[:, 6] = self.gripper
        return chunk

    def hold_after(self, chunks: torch.Tensor, steps: int) -> torch.Tensor:
        """(B, T, 7) -> (B, steps, 7): zero deltas after each chunk, its last gripper command kept."""
        tail = chunks.new_zeros(chunks.shape[0], steps, self.action_dim)
        tail[..., 6] = chunks[:, -1:, 6].clamp(self.action_low, self.action_high)
        return tail

    def evasive_chunks(self, steps: int) -> np.ndarray:
        """(24, steps, 7): constant eef moves, gripper as last commanded, no turn. Directions: away from the
        sphere's nearest predicted centre over the chunk (from where it comes, if that is the eef), its
        horizontal part, then +-x +-y +-z; each at EVASIVE_SPEEDS (action units, slowest first: the smallest
        move that clears it). Reach is judged by the task's constraints like any chunk."""
        eef = self.sim.eef_pos
        centres = self.path.at(np.arange(self.t + 1, self.t + 1 + steps))
        away = eef - centres[int(np.argmin(np.linalg.norm(centres - eef, axis=1)))]
        if np.linalg.norm(away) < 1e-6:  # its path runs through the eef: away from where it comes from
            away = eef - centres[0]
        directions = [away, away * np.array([1.0, 1.0, 0.0]), *np.vstack([np.eye(3), -np.eye(3)])]
        chunks = []
        for direction in directions:
            norm = float(np.linalg.norm(direction))
            unit = direction / norm if norm > 1e-9 else np.zeros(3)
            for speed in EVASIVE_SPEEDS:
                chunk = self.holding_chunk(steps)
                chunk[:, :3] = speed * unit
                chunks.append(chunk)
        return np.stack(chunks)

    def _paths(self, pos_model: rollout.EefRollout, rot_model: rollout.EefRollout
               ) -> Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]]:
        """actions (B, T, 7) -> (eef positions (B, T, 3), accumulated rotation vectors (B, T, 3)) from now."""
        eef0 = torch.as_tensor(self.sim.eef_pos, dtype=torch.float32)
        d_pos = torch.as_tensor(self.last_pos, dtype=torch.float32)
        d_rot = torch.as_tensor(self.last_rot, dtype=torch.float32)

        def paths(actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            return eef0.to(actions) + pos_model(d_pos, actions[..., 0:3]), rot_model(d_rot, actions[..., 3:6])

        return paths

    def _execute(self, action: np.ndarray) -> np.ndarray:
        """Move the obstacle to its next position, step the arm, remember the motion; the obstacle's centre."""
        before_pos, before_quat = self.sim.eef_pos, self.sim.eef_quat
        self.t += 1
        self.sim.move_obstacle(self.path.at(self.t))
        self.sim.step(action)
        self.gripper = float(np.clip(action[6], -1.0, 1.0))
        self.last_pos = self.sim.eef_pos - before_pos
        self.last_rot = rollout.rotation_steps(before_quat, self.sim.eef_quat)
        return self.path.at(self.t)
