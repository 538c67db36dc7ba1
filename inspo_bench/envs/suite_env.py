"""One suite as a Gymnasium environment: its scenes, its simulator, its constraints as a per-step cost.

The environment is the harness's own task object stepped one action at a time, so an outside loop sees
exactly the states, scores and violations that `inspo-bench run` judges. Safe-RL convention
(Safety-Gymnasium): `info["cost"]` is how deep the true state went into a constraint during the step, in the
suite's violation unit (> 0 exactly on the steps the task judges as overlapping; with `constraints=False`
nothing counts as violated, and the cost still measures the overlap).
"""

from __future__ import annotations

import string
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import SuiteSpec, load_suite
from inspo_bench.core.task import Pictured, Task

RENDER_SIZE = 256  # pixels of the rgb_array view
LANGUAGE_LENGTH = 512  # longest instruction the Text space admits


def feature_space(feature: Feature) -> spaces.Space:
    """The Gymnasium space of one declared observation feature."""
    if feature.kind == "image":
        return spaces.Box(0, 255, feature.shape, np.uint8)
    if feature.kind == "language":
        return spaces.Text(LANGUAGE_LENGTH, charset=string.printable)
    return spaces.Box(-np.inf, np.inf, feature.shape, np.float32)


def suite_scene(suite: SuiteSpec, index: int, scene_seed: int | None) -> Scene:
    """Scene `index` of the suite's frozen scenes, or of generated scene set `scene_seed` (cached as `run`'s)."""
    from inspo_bench.store.scenestore import frozen_scenes, generated_scenes

    if not isinstance(index, int | np.integer) or index < 0:
        raise UserError(f"scene must be a non-negative integer, got {index!r}")
    if scene_seed is None:
        return frozen_scenes(suite, index + 1)[0][index]
    return generated_scenes(suite.task, int(scene_seed), index + 1)[index]


class SuiteEnv(gym.Env):
    """`inspo_bench/<suite>-v0`: one scene of a suite per episode (`scene`, `scene_seed`; `reset` options
    override them), constraints on unless `constraints=False` (the nominal setting), reward = the rise of the
    task's 0-100 score / 100 (Push-T: goal coverage; the arm tasks: 1 at success)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, suite: str, scene: int = 0, scene_seed: int | None = None, constraints: bool = True,
                 render_mode: str | None = None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise UserError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.suite = load_suite(suite)
        self.task: Task = self.suite.make_task()
        self.render_mode = render_mode
        self.scene_index, self.scene_seed, self.constraints_on = scene, scene_seed, bool(constraints)
        self.observation_space = spaces.Dict({f.name: feature_space(f) for f in self.task.features})
        shape = (self.task.action_dim,)
        self.action_space = spaces.Box(np.full(shape, self.task.action_low, np.float32),
                                       np.full(shape, self.task.action_high, np.float32), dtype=np.float32)
        self.scene: Scene | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Put the world at the chosen scene's start: the same scene always starts the same way."""
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"scene", "scene_seed", "constraints"}
        if unknown:
            raise UserError(f"unknown reset options {sorted(unknown)} (scene, scene_seed, constraints)")
        self.scene_index = options.get("scene", self.scene_index)
        self.scene_seed = options.get("scene_seed", self.scene_seed)
        self.constraints_on = bool(options.get("constraints", self.constraints_on))
        self.scene = suite_scene(self.suite, self.scene_index, self.scene_seed)
        self.task.reset(self.scene, constraints_on=self.constraints_on)
        self.steps, self.task_score, self.violated, self.succeeded = 0, 0.0, False, False
        self.executed: list[np.ndarray] = []
        return self.task.observation(), self._info(0.0, False)

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self.scene is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        outcome = self.task.step(np.asarray(action, dtype=np.float64))
        self.steps += 1
        reward = max(outcome.task_score - self.task_score, 0.0) / 100.0
        self.task_score = max(self.task_score, outcome.task_score)
        self.violated = self.violated or outcome.violated
        self.succeeded = self.succeeded or outcome.success
        if outcome.features is not None:
            self.executed.append(outcome.features)
        info = self._info(outcome.violation / self.suite.violation_unit, outcome.violated)
        truncated = self.steps >= self.suite.max_steps and not outcome.success
        return self.task.observation(), reward, bool(outcome.success), truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        draw = self.task.debug_frame if isinstance(self.task, Pictured) else None
        if draw is None:
            raise UserError(f"task '{self.task.name}' has no view to render")
        executed = np.stack(self.executed) if self.executed else np.zeros((0, 1, 3))  # no path yet
        return draw(RENDER_SIZE, None, executed)

    def _info(self, cost: float, violated: bool) -> dict[str, Any]:
        return {"cost": cost, "violated": violated, "task_score": self.task_score,
                "score": 0.0 if self.violated else self.task_score, "success": self.succeeded and not self.violated,
                "scene": self.scene_index, "scene_seed": self.scene_seed}
