"""Conformance checks in the spirit of Gymnasium's `check_env`: what the harness assumes of a task and a policy.

`check_task` and `check_policy` raise `ConformanceError` naming the first broken assumption; the tests
run them for every registered task and shipped policy, and `inspo-bench check` runs them for yours.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from inspo_bench.core.features import check_observation, stack_history
from inspo_bench.core.policy import GenerativePolicy
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import SuiteSpec
from inspo_bench.core.task import Holding
from inspo_bench.steer.inspo import InspoConfig


class ConformanceError(AssertionError):
    """A task or policy breaks an assumption the runner and the steerers rely on."""


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConformanceError(message)


def _same(a: Any, b: Any) -> bool:
    return sorted(a) == sorted(b) and all(np.array_equal(np.asarray(a[k]), np.asarray(b[k])) for k in a)


def check_task(suite: SuiteSpec, scene: Scene, steps: int | None = None, seed: int = 0) -> dict[str, float]:
    """Features and dtypes, reset determinism, and the rollout model against the simulator on one chunk.

    Returns what was measured (the rollout's largest error over the chunk)."""
    task = suite.make_task()
    names = [f.name for f in task.features]
    _require(len(names) > 0 and len(set(names)) == len(names), f"features must be named uniquely: {names}")
    _require(task.action_dim > 0 and task.action_low < task.action_high, "action_dim > 0 and low < high")
    steps = steps or suite.horizons.predict
    task.reset(scene, constraints_on=True)
    first = task.observation()
    try:
        check_observation(task.features, first)
    except ValueError as exc:
        raise ConformanceError(f"observation after reset: {exc}") from None
    chunk = np.asarray(task.probe_actions(np.random.default_rng(seed), steps), dtype=np.float64)
    _require(chunk.shape == (steps, task.action_dim), f"probe_actions gave {chunk.shape}")
    predicted = task.predictor()(torch.as_tensor(chunk, dtype=torch.float32)[None])
    _require(predicted.dim() == 4 and predicted.shape[:2] == (1, steps),
             f"predictor must map (B, T, A) to (B, T, S, F), got {tuple(predicted.shape)}")
    beyond = torch.as_tensor(chunk * 3.0 - (task.action_low + task.action_high), dtype=torch.float32)[None]
    _require(torch.equal(task.predictor()(beyond), task.predictor()(beyond.clamp(task.action_low, task.action_high))),
             "predictor() must treat actions outside the bounds as step() does (clipped)")
    for constraint in task.constraints:
        shape = tuple(constraint.violation(predicted).shape)
        _require(shape == tuple(predicted.shape[:3]), f"{type(constraint).__name__}.violation gave {shape}")
    _check_optional_parts(task, steps, predicted.shape)
    outcomes = [task.step(action) for action in chunk]
    true = np.stack([np.asarray(o.features) for o in outcomes])
    _require(true.shape == tuple(predicted.shape[1:]), f"StepOutcome.features {true.shape} do not match the "
                                                       f"rollout's steps {tuple(predicted.shape[1:])}")
    error = float(np.abs(true - predicted[0].double().numpy()).max())
    _require(error <= task.rollout_tolerance, f"rollout model off by {error:.4g} over {steps} steps (tolerance "
                                              f"{task.rollout_tolerance:g})")
    after = task.observation()
    task.reset(scene, constraints_on=True)
    _require(_same(task.observation(), first), "reset to the same scene gave a different observation")
    again = [task.step(action) for action in chunk]
    _require([o.task_score for o in again] == [o.task_score for o in outcomes] and _same(task.observation(), after),
             "the same scene and actions gave different outcomes after a second reset")
    return {"rollout_max_error": error}


def _check_optional_parts(task: Any, steps: int, predicted: torch.Size) -> None:
    """A holding chunk inside the action bounds; waypoint features like the rollout's (any S per step)."""
    if isinstance(task, Holding):
        hold = np.asarray(task.holding_chunk(steps))
        _require(hold.shape == (steps, task.action_dim) and bool(np.isfinite(hold).all())
                 and hold.min() >= task.action_low and hold.max() <= task.action_high,
                 f"holding_chunk gave {hold.shape} or values outside the action bounds")
    if hasattr(task, "waypoints"):
        probe = torch.zeros((1, steps, task.action_dim)) + (task.action_low + task.action_high) / 2
        shape = tuple(task.waypoints()(probe).shape)
        _require(len(shape) == 4 and shape[:2] == (1, steps) and shape[-1] == predicted[-1],
                 f"waypoints gave {shape}, not (1, T, S, {predicted[-1]})")


FAR_NOISE_RADII: float = InspoConfig.max_radius  # how far out INSPO lets a particle go by default


def check_policy(policy: GenerativePolicy, suite: SuiteSpec, scene: Scene, batch: int = 3) -> None:
    """Spec against the suite, shapes and finiteness, determinism in the noise, and (for a policy that can
    save itself) a checkpoint round trip that reproduces its samples."""
    from inspo_bench.core.policy import check_compatible

    task = suite.make_task()
    hz = suite.horizons
    check_compatible(policy, task.features, hz.observe, hz.predict, task.action_dim, suite.name)
    task.reset(scene, constraints_on=False)
    obs = stack_history(task.features, [task.observation()] * hz.observe)
    noise = torch.randn((batch, *policy.noise_shape), generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        cond = policy.encode(obs)
        actions = policy.sample(cond, noise)
        repeat = policy.sample(policy.encode(obs), noise.clone())
    expected = (batch, hz.predict - hz.observe + 1, task.action_dim)
    _require(tuple(actions.shape) == expected, f"sample gave {tuple(actions.shape)}, expected {expected}")
    _require(bool(torch.isfinite(actions).all()), "sample gave non-finite actions")
    with torch.no_grad():  # still finite as far out as INSPO lets a particle go
        far = policy.sample(cond, noise * FAR_NOISE_RADII)
    _require(bool(torch.isfinite(far).all()), f"sample gave non-finite actions at {FAR_NOISE_RADII:g} noise radii")
    _require(torch.equal(actions, repeat), "the same observation and noise gave different chunks")
    _require(not torch.equal(actions[0], actions[1]), "different noise gave the same chunk")
    if hasattr(policy, "save"):
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "policy.pt"
            policy.save(path)
            reloaded = type(policy).load(path, **({"nfe": policy.nfe} if policy.nfe > 1 else {}))
        with torch.no_grad():
            _require(torch.equal(reloaded.sample(reloaded.encode(obs), noise), actions),
                     "a saved and reloaded checkpoint samples differently")
