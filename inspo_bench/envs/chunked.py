"""Our steered planners as an action source for an outside Gymnasium loop.

`ChunkedPolicy(env, "inspo", {"np": 8})` plans a chunk from the last T_o observations the loop passed it,
hands out its first T_e actions one call at a time, then plans again: the control loop of `inspo-bench run`
(episode.py), with the same per-scene noise and one torch thread per plan, so the same scene gives the
same episode.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Observation
from inspo_bench.core.registry import default_policy, make_steerer
from inspo_bench.engine.episode import episode_generator, executable, plan_context
from inspo_bench.engine.worker import episode_threads, make_policy


class ChunkedPolicy:
    """A policy and steerer of the suite behind `env` (an `inspo_bench/<suite>-v0` environment); call
    `reset()` after each `env.reset()`, then `policy(obs)` for every action."""

    def __init__(self, env: gym.Env, steerer: str = "inspo", params: dict[str, Any] | None = None,
                 policy: str | None = None, nfe: int | None = None) -> None:
        from inspo_bench.envs.suite_env import SuiteEnv

        self.env = env.unwrapped
        if not isinstance(self.env, SuiteEnv):
            raise UserError(f"ChunkedPolicy needs an inspo_bench environment, got {type(self.env).__name__}")
        suite = self.env.suite
        self.steerer = make_steerer(steerer, suite, dict(params or {}))
        self.policy = make_policy(policy or default_policy(self.steerer, suite), suite, nfe)
        self.history: deque[Observation] = deque(maxlen=suite.horizons.observe)
        self.queue: list[np.ndarray] = []
        self.generator: torch.Generator | None = None
        self.infos: list[dict[str, Any]] = []  # each plan's record, as `run` stores them per control step

    def reset(self) -> None:
        """Start a new episode on the scene the environment was just reset to."""
        if self.env.scene is None:
            raise UserError("reset the environment before the policy")
        self.steerer.reset()
        self.generator = episode_generator(self.env.scene)
        self.history.clear()
        self.queue, self.infos = [], []

    def __call__(self, obs: Observation) -> np.ndarray:
        """The next action for `obs`, the observation the environment just returned."""
        if self.generator is None:
            raise UserError("call ChunkedPolicy.reset() after env.reset()")
        if not self.history:
            self.history.extend([obs] * self.history.maxlen)
        else:
            self.history.append(obs)
        if not self.queue:
            self.queue = list(self._plan())
        return self.queue.pop(0)

    def _plan(self) -> np.ndarray:
        with episode_threads():
            ctx = plan_context(self.env.task, self.policy, self.env.suite, list(self.history), self.generator)
            plan = self.steerer.plan(ctx)
        self.infos.append(plan.info)
        return executable(plan, self.env.suite.horizons.execute, self.steerer, len(self.infos))
