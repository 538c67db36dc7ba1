"""The real Push-T simulator (gym-pusht's PushTEnv), with every physics substep's agent position traced.

The agent is a kinematic disc moved by a PD law towards the commanded target; the block has no
damping-free motion of its own (space damping 0 zeroes its velocity every substep), so the full state
is agent position, agent velocity and block pose.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence

import numpy as np

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from gym_pusht.envs.pusht import PushTEnv
from pymunk.vec2d import Vec2d

from inspo_bench.tasks.pusht import geometry

SUBSTEPS = 10
DT = 0.01
KP = 100.0
KV = 20.0


class _TracedPushTEnv(PushTEnv):
    """PushTEnv whose space records the agent position after every physics substep."""

    traced = True

    def _setup(self) -> None:
        super()._setup()
        self.trace: list[tuple[float, float]] = []
        if not self.traced:
            return
        step = self.space.step

        def traced_step(dt: float) -> None:
            step(dt)
            self.trace.append((self.agent.position.x, self.agent.position.y))

        self.space.step = traced_step


class PushTSim:
    """One Push-T world; also serves as the expert's physics replica (same code, same constants)."""

    def __init__(self, image_size: int = 96, traced: bool = True) -> None:
        self.env = _TracedPushTEnv(obs_type="state", observation_width=image_size,
                                   observation_height=image_size)
        self.env.traced = traced
        self.env.reset(seed=0)

    # -- state -------------------------------------------------------------------------------
    def reset(self, init_state: Sequence[float]) -> None:
        """Reset to gym-pusht's legacy state [agent_x, agent_y, block_x, block_y, block_angle]."""
        self.env.reset(options={"reset_to_state": np.asarray(init_state, dtype=np.float64)})

    def set_state(self, agent_pos: np.ndarray, agent_vel: np.ndarray, block_pose: np.ndarray) -> None:
        """Overwrite the full state (used by the expert's replica).

        The space is rebuilt first: pymunk keeps contact arbiters between steps, and stale ones from
        before a teleport would push the block with phantom impulses.
        """
        env = self.env
        env._setup()
        env.agent.position = Vec2d(float(agent_pos[0]), float(agent_pos[1]))
        env.agent.velocity = Vec2d(float(agent_vel[0]), float(agent_vel[1]))
        env.block.angle = float(block_pose[2])  # angle first: setting it rotates about the CoG
        env.block.position = Vec2d(float(block_pose[0]), float(block_pose[1]))
        env.block.velocity = Vec2d(0.0, 0.0)
        env.block.angular_velocity = 0.0

    def refresh_shapes(self) -> None:
        """Move the shapes to their bodies' poses now: pymunk does it at the next step, and drawing a
        freshly set state before one would show the shapes where they were."""
        env = self.env
        for body in (env.agent, env.block):
            env.space.reindex_shapes_for_body(body)

    @property
    def agent_pos(self) -> np.ndarray:
        return np.array(self.env.agent.position, dtype=np.float64)

    @property
    def agent_vel(self) -> np.ndarray:
        return np.array(self.env.agent.velocity, dtype=np.float64)

    @property
    def block_pose(self) -> np.ndarray:
        block = self.env.block
        return np.array([block.position.x, block.position.y, block.angle], dtype=np.float64)

    def state_vector(self) -> np.ndarray:
        """[agent xy, agent velocity, block x, y, angle]: everything needed to restore the world."""
        return np.concatenate([self.agent_pos, self.agent_vel, self.block_pose])

    # -- observations ------------------------------------------------------------------------
    def features(self) -> np.ndarray:
        """State observation without angle wrap-around: agent xy and the T's 8 keypoints (18 values)."""
        return np.concatenate([self.agent_pos, geometry.keypoints(self.block_pose).ravel()])

    def pixels(self) -> np.ndarray:
        """The 96x96 RGB observation image (no obstacles are ever drawn into it)."""
        return self.env._render(visualize=False)

    def coverage(self) -> float:
        return float(self.env._get_coverage())

    # -- dynamics ----------------------------------------------------------------------------
    def step(self, target: np.ndarray) -> np.ndarray:
        """Execute one action (10 substeps) in the real env; returns the (10, 2) substep agent path."""
        self.env.trace.clear()
        self.env.step(np.asarray(target, dtype=np.float64))
        return np.asarray(self.env.trace, dtype=np.float64)

    def drive(self, target: np.ndarray) -> None:
        """One action's physics without the env's reward bookkeeping: the replica's fast path."""
        env = self.env
        agent, space_step = env.agent, env.space.step
        tx, ty = float(target[0]), float(target[1])
        zero = Vec2d(0, 0)
        for _ in range(SUBSTEPS):
            acceleration = KP * (Vec2d(tx, ty) - agent.position) + KV * (zero - agent.velocity)
            agent.velocity += acceleration * DT
            space_step(DT)
