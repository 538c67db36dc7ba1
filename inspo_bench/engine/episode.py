"""One episode: reset to the scene, then observe -> plan -> execute T_e actions -> judge true states."""

from __future__ import annotations

import time
import traceback
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch

from inspo_bench.core.device import CPU_DEVICE
from inspo_bench.core.features import Observation, stack_history
from inspo_bench.core.policy import GenerativePolicy
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import SuiteSpec
from inspo_bench.core.steerer import Plan, PlanContext, Steerer
from inspo_bench.core.task import Evading, Holding, HoldsAfter, StepOutcome, Task, WithWaypoints
from inspo_bench.steer.cost import NonFiniteActions


class EpisodeObserver(Protocol):
    """Watches an episode as it is played (replays for figures and videos); never changes what happens."""

    def planned(self, ctx: PlanContext, plan: Plan) -> None: ...

    def stepped(self, env_step: int, outcome: StepOutcome) -> None: ...


@dataclass
class EpisodeResult:
    scene_index: int
    seed: int
    status: str  # 'done' | 'failed'
    task_score: float = 0.0
    task_success: bool = False
    violated: bool = False
    violation_steps: int = 0
    steps: int = 0
    control_steps: int = 0
    plan_s: list[float] = field(default_factory=list)
    wall_s: float = 0.0
    started: float = 0.0  # wall-clock start (time.time()), comparable across processes
    error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def score(self) -> float:
        """The paper's score: an episode with any violation counts 0."""
        return 0.0 if self.violated else self.task_score

    @property
    def success(self) -> bool:
        return self.task_success and not self.violated


def play_episode(task: Task, policy: GenerativePolicy, steerer: Steerer, scene: Scene, suite: SuiteSpec,
                 nominal: bool = False, observer: EpisodeObserver | None = None,
                 device: torch.device = CPU_DEVICE) -> EpisodeResult:
    """Play one scene to success or the step limit (the policy computing on `device`, where it already is);
    an exception becomes a 'failed' result."""
    start = time.perf_counter()
    result = EpisodeResult(scene.index, scene.seed, "done", started=time.time())
    try:
        _play(task, policy, steerer, scene, suite, nominal, result, observer, device)
    except Exception as exc:  # one broken episode must not sink the run: record it
        result.status = "failed"
        result.error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"
    result.wall_s = time.perf_counter() - start
    return result


def _play(task: Task, policy: GenerativePolicy, steerer: Steerer, scene: Scene, suite: SuiteSpec,
          nominal: bool, result: EpisodeResult, observer: EpisodeObserver | None, device: torch.device) -> None:
    hz = suite.horizons
    task.reset(scene, constraints_on=not nominal)
    steerer.reset()
    generator = episode_generator(scene)
    history = deque([task.observation()] * hz.observe, maxlen=hz.observe)
    would_violate = 0
    plan_infos: list[dict[str, Any]] = []
    violating_plans: list[int] = []  # control steps (from 1) whose executed actions broke a constraint
    while result.steps < suite.max_steps and not result.task_success:
        ctx = plan_context(task, policy, suite, history, generator, device)
        tic = time.perf_counter()
        plan = steerer.plan(ctx)
        result.plan_s.append(time.perf_counter() - tic)
        result.control_steps += 1
        plan_infos.append(plan.info)
        if observer is not None:
            observer.planned(ctx, plan)
        executed = executable(plan, hz.execute, steerer, result.control_steps)
        for i, action in enumerate(executed):
            outcome = task.step(action)
            result.steps += 1
            result.task_score = max(result.task_score, outcome.task_score)
            result.task_success = result.task_success or outcome.success
            result.violation_steps += int(outcome.violated)
            if outcome.violated and violating_plans[-1:] != [result.control_steps]:
                violating_plans.append(result.control_steps)
            would_violate += int(outcome.overlap)
            if observer is not None:
                observer.stepped(result.steps, outcome)
            if i >= len(executed) - hz.observe:  # only the T_o observations the next call sees (images cost)
                history.append(task.observation())
            if result.task_success or result.steps >= suite.max_steps:
                break
    result.violated = result.violation_steps > 0
    result.extra = {"constraint_overlap_steps": would_violate, "plan_s": [round(t, 6) for t in result.plan_s],
                    "plan_info": _summarize(plan_infos), "violating_control_steps": violating_plans}


def episode_generator(scene: Scene) -> torch.Generator:
    """The noise source of one episode: seeded by its scene alone, never by what a worker played before."""
    return torch.Generator().manual_seed(scene.seed)


def plan_context(task: Task, policy: GenerativePolicy, suite: SuiteSpec, history: Sequence[Observation],
                 generator: torch.Generator, device: torch.device = CPU_DEVICE) -> PlanContext:
    """What a steerer sees at one control step: the last T_o observations, the task's rollout model,
    constraints and backups from its current state."""
    hz = suite.horizons
    chunk_length = hz.predict - hz.observe + 1  # the actions a policy returns from the current step on
    return PlanContext(policy=policy, obs=stack_history(task.features, history),
                       predict=task.predictor(), constraints=task.constraints, margin=suite.plan_margin,
                       execute=hz.execute, generator=generator,
                       bounds=(task.action_low, task.action_high), violation_unit=suite.violation_unit,
                       hold=task.holding_chunk(chunk_length) if isinstance(task, Holding) else None,
                       waypoints=task.waypoints() if isinstance(task, WithWaypoints) else None,
                       evasive=task.evasive_chunks(chunk_length) if isinstance(task, Evading) else None,
                       hold_after=task.hold_after if isinstance(task, HoldsAfter) else None, device=device)


def executable(plan: Plan, execute: int, steerer: Steerer, control_step: int) -> np.ndarray:
    """The plan's first T_e actions; NonFiniteActions if any is NaN/Inf (never sent to the robot)."""
    executed = plan.actions[:execute]
    if not np.all(np.isfinite(executed)):
        raise NonFiniteActions(f"steerer '{steerer.name}' returned non-finite actions at control step "
                               f"{control_step}; nothing was executed")
    return executed


def _summarize(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-control-step planner records, column-wise (numbers only) to keep the JSON small."""
    keys = sorted({k for info in infos for k, v in info.items() if isinstance(v, int | float | bool)})
    return {k: [info.get(k) for info in infos] for k in keys}
