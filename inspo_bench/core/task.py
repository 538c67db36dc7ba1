"""The one protocol every task implements, its package descriptor, and what one executed action reports."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from inspo_bench.core.constraints import Constraint
from inspo_bench.core.features import Feature, Observation
from inspo_bench.core.scene import Scene


@dataclass(frozen=True)
class StepOutcome:
    task_score: float  # this step's score, 0-100
    success: bool
    violated: bool  # a constraint was broken by the true state during this step
    overlap: bool  # same test, made even when constraints are off (nominal runs)
    # The true constrained features of this step, shaped like one step of `predictor()`'s output (S, F):
    # the conformance check compares them with the rollout model's prediction.
    features: np.ndarray | None = None
    # How deep the true state is inside the constraint it breaks most (the task's length unit; > 0 exactly when
    # `overlap`): the per-step cost of the Gymnasium environments (envs/). Last, so positional outcomes still work.
    violation: float = 0.0


class Task(Protocol):
    """A real simulator seen through the runner's loop: reset to a scene, observe, predict, step.

    `features` declares the observation (`observation()` returns one array per feature). `predictor()`
    freezes the current state and returns a differentiable map from action chunks (B, T, action_dim) to the
    features (B, T, S, F) the `constraints` judge; `constraints` is empty in nominal runs.
    `rollout_tolerance` is how far (largest absolute error over a chunk, in the features' own units) the
    rollout model may drift from the simulator over one predicted chunk of `probe_actions`.
    """

    name: str
    features: tuple[Feature, ...]
    action_dim: int
    action_low: float
    action_high: float
    rollout_tolerance: float

    def reset(self, scene: Scene, constraints_on: bool = True) -> None: ...

    def observation(self) -> Observation: ...

    @property
    def constraints(self) -> Sequence[Constraint]: ...

    def predictor(self) -> Callable[[torch.Tensor], torch.Tensor]: ...

    def step(self, action: np.ndarray) -> StepOutcome: ...

    def probe_actions(self, rng: np.random.Generator, steps: int) -> np.ndarray:
        """A plausible chunk (steps, action_dim) from the current state, for checking the rollout model."""
        ...

    # Optional parts are the small protocols below (Holding, WithWaypoints, HoldsAfter, Evading, Restorable,
    # GroupedRendering, Pictured): the harness asks `isinstance`, and a task without one does without it.


@runtime_checkable
class Holding(Protocol):
    """A task that can brake and stay where the robot is: INSPO's last verified backup."""

    def holding_chunk(self, steps: int) -> np.ndarray:
        """(steps, action_dim): the actions that stop the robot and keep it (and what it holds) there."""
        ...


@runtime_checkable
class WithWaypoints(Protocol):
    """A task whose commands can be read as the states they ask for (the paper's action projection target)."""

    def waypoints(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """chunks (B, T, A) -> features (B, T, S, F) as `predictor()` returns them, as if every command were
        reached exactly."""
        ...


@runtime_checkable
class Restorable(Protocol):
    """A task that can put its world in a state a demonstration stored (its `state` row), so that its own
    `observation()` renders it (image datasets, training/frames.py)."""

    def restore(self, state: np.ndarray) -> None: ...


@runtime_checkable
class GroupedRendering(Protocol):
    """A multi-world task (LIBERO: one world per task): stored rows render fastest grouped by world."""

    def render_group(self, state: np.ndarray) -> int: ...


@runtime_checkable
class Pictured(Protocol):
    """A task with a debug view: the state as people see it, constraints drawn even where the policy never
    sees them (figures, videos, the Gymnasium environments' rgb_array)."""

    def debug_frame(self, size: int, planned: np.ndarray | None, executed: np.ndarray) -> np.ndarray:
        """planned (T, S, F) | None, executed (M, S, F) -> (size, size, 3) uint8."""
        ...


@runtime_checkable
class HoldsAfter(Protocol):
    """A task that can say, for planned chunks, the actions that stop and stay where each chunk ends: INSPO's
    terminal check (`--terminal hold`) rolls a chunk and this tail out together, so a plan it accepts ends
    where holding still is known to be safe (recursive feasibility)."""

    def hold_after(self, chunks: torch.Tensor, steps: int) -> torch.Tensor:
        """chunks (B, T, A) -> (B, steps, A): the holding actions after each chunk's last one."""
        ...


@runtime_checkable
class Evading(Protocol):
    """A task whose obstacle moves, so that holding still may not be safe: it proposes evasive chunks (move
    the robot away from the obstacle's path, several directions and speeds), INSPO's last verified backup
    (`--evade on`) and, with `--terminal evade`, the continuations its terminal check may rely on."""

    def evasive_chunks(self, steps: int) -> np.ndarray:
        """(K, steps, A) within the action bounds, in the order they are tried, from the current state."""
        ...


@dataclass(frozen=True)
class TaskPackage:
    """Everything the harness knows about a task, registered once (`registry.TASK_PACKAGES`).

    Entries are import paths (`module:attr`), imported on first use; the optional ones may be empty for a
    task that ships frozen scenes and no expert. `score_label` heads the table's score column: "Score" for
    a continuous 0-100 score, "SR" for success rate. `length_unit` names the unit of the suite's
    `violation_unit` (what one unit of constraint violation is), for help texts and docs.
    """

    name: str
    task: str
    score_label: str = "SR"
    length_unit: str = "m"
    scene_generator: str = ""  # f(scene_seed, index) -> Scene
    heldout_start: str = ""  # f(np.random.Generator) -> start state (obstacle-free held-out evaluation)
    demo_episode: str = ""  # f(seed, index) -> one expert demonstration (see demos.py)
    demo_episodes: int = 200  # `inspo-bench demos TASK`'s default count
    count_trials: int = 0  # a run of exactly this many trials is tabled as counts (# Success, # Collision)
    scene_version: int = 1  # bump when the scene generator's output changes: cached generated scenes are redone
    task_version: int = 1  # bump when the same actions play out otherwise: older runs are other runs (identity.py)
    render_version: int = 1  # bump when a restored state is drawn otherwise: older frame caches are redone (frames.py)

    @staticmethod
    def shipped(package: str, task_class: str, score_label: str, length_unit: str,
                demo_episodes: int = 200, count_trials: int = 0, scene_version: int = 1,
                task_version: int = 1, render_version: int = 1) -> TaskPackage:
        """A task package laid out as the shipped ones are: `task.py` holds the task class, `scenes.py`
        `generate_scene` and `random_start`, `demos.py` `demo_episode`."""
        return TaskPackage(name=package.rsplit(".", 1)[-1], task=f"{package}.task:{task_class}",
                           score_label=score_label, length_unit=length_unit,
                           scene_generator=f"{package}.scenes:generate_scene",
                           heldout_start=f"{package}.scenes:random_start", demo_episode=f"{package}.demos:demo_episode",
                           demo_episodes=demo_episodes, count_trials=count_trials, scene_version=scene_version,
                           task_version=task_version, render_version=render_version)

    def load(self, what: str) -> Any:
        from inspo_bench.core.errors import UserError
        from inspo_bench.core.plugins import load_object

        path = getattr(self, what)
        if not path:
            raise UserError(f"task '{self.name}' has no {what.replace('_', ' ')}")
        return load_object(path)

    def task_class(self) -> type:
        return self.load("task")

    def scenes(self) -> Callable[[int, int], Scene]:
        return self.load("scene_generator")

    def random_start(self) -> Callable[[np.random.Generator], Any]:
        return self.load("heldout_start")

    def demos(self) -> Callable[[int, int], dict[str, Any]]:
        return self.load("demo_episode")
