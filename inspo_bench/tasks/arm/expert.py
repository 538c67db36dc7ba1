"""What the scripted robosuite experts share: proportional control of the end-effector pose in OSC_POSE
deltas, and the recording loop that turns an expert into a demonstration."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from inspo_bench.core.scene import Scene, derive_seed
from inspo_bench.tasks.arm.sim import POS_SCALE, ROT_SCALE, ArmSim


def pose_command(sim: ArmSim, target: np.ndarray, wanted: Rotation, grip: float, speed: float) -> np.ndarray:
    """The delta action that moves the eef toward `target` (position capped at `speed` per axis) and turns
    it toward the orientation `wanted` (capped at 0.5), with the gripper command `grip`."""
    pos = np.clip((target - sim.eef_pos) / POS_SCALE * 2.0, -speed, speed)
    current = Rotation.from_quat(sim.eef_quat)
    rot = np.clip((wanted * current.inv()).as_rotvec() / ROT_SCALE * 2.0, -0.5, 0.5)
    return np.concatenate([pos, rot, [grip]])


class Expert(Protocol):
    done: bool

    def act(self, sim: Any) -> np.ndarray: ...


def run_expert(sim: Any, expert: Expert, max_steps: int, on_step: Any = None,
               perturb: Callable[[Expert, np.ndarray], np.ndarray] | None = None) -> dict[str, Any]:
    """Play the expert until the task succeeds and the expert says it is done (or max_steps); returns
    obs, actions, states, success, steps. With `perturb`, the arm executes perturb(expert, action) while the
    expert's own action is recorded (DART): the demonstrations then show how the expert corrects a
    deviation, which a policy's compounding errors or a steerer's detour lead it into."""
    obs, actions, states = [], [], []
    success = False
    for _ in range(max_steps):
        obs.append(sim.observation())
        states.append(sim.get_state())
        action = expert.act(sim)
        actions.append(action.astype(np.float32))
        sim.step(action if perturb is None else perturb(expert, action))
        if on_step is not None:
            on_step(sim)
        success = success or sim.success()
        if success and expert.done:
            break
    return {"obs": np.array(obs), "action": np.array(actions), "state": np.array(states), "success": success,
            "steps": len(actions)}


def solvable_scene(task: str, seed: int, index: int, random_start: Callable[[np.random.Generator], tuple],
                   solves: Callable[[tuple, int], bool], tries: int = 20) -> Scene:
    """Scene `index` of set `seed`: the first start the expert solves (with its style drawn from a seed of
    the same attempt), so every benchmark trial is solvable; its noise seed follows from (seed, index)."""
    for attempt in range(tries):
        start = random_start(np.random.default_rng(derive_seed(f"{task}-scene", seed, index, attempt)))
        if solves(start, derive_seed(f"{task}-scene-expert", seed, index, attempt)):
            return Scene(index, derive_seed(f"{task}-noise", seed, index), start, ())
    raise RuntimeError(f"no solvable {task} start for scene {index} of seed {seed} in {tries} tries")
