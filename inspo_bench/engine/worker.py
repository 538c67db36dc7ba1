"""What plays episodes in a process: the suite's task, the policy and the steerer, built once and reused.

A `Recipe` is everything a worker needs (picklable), so local processes and Ray actors build the same
worker from it; `run_config` is what identifies the runs a recipe makes.
"""

from __future__ import annotations

import inspect
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

import torch

from inspo_bench.core import registry
from inspo_bench.core.device import CPU, place_policy, resolve_device
from inspo_bench.core.errors import UserError
from inspo_bench.core.policy import GenerativePolicy, check_compatible
from inspo_bench.core.registry import default_policy, make_steerer
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import SuiteSpec, load_suite
from inspo_bench.core.steerer import Accelerable, traits
from inspo_bench.engine.episode import EpisodeObserver, EpisodeResult, play_episode
from inspo_bench.store.identity import task_version_entry

# Every episode runs with one torch thread, whatever --workers is: floating-point reductions depend on the
# thread count, and Push-T's contact dynamics amplify 1e-7 differences into different episodes.
EPISODE_THREADS = 1
WARM_UP_CALLS = 3  # planning calls of the untimed, unrecorded episode a cold worker plays first


@contextmanager
def episode_threads() -> Iterator[None]:
    """Torch on EPISODE_THREADS inside the block, as in a worker process (same rounding), then as before."""
    threads = torch.get_num_threads()
    torch.set_num_threads(EPISODE_THREADS)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


@dataclass(frozen=True)
class Recipe:
    """Everything a worker process needs to rebuild task, policy and steerer (picklable)."""

    suite_path: str
    steerer: str
    params: dict[str, Any] = field(default_factory=dict)
    policy: str | None = None
    nominal: bool = False
    nfe: int | None = None  # multi-step policies: sampler steps
    fast: bool = False  # compiled U-Net (policies/fast.py) and INSPO graphs (steer/passes.py): other rounding
    device: str = CPU  # where policy, rollout model, cost and steerer compute (device.py); the simulator: CPU

    @classmethod
    def of_run(cls, run: Any, params: dict[str, Any]) -> Recipe:
        """The recipe that made a stored run (a `runs` row; `params` in today's form): its suite, steerer,
        policy, nominal flag, sampler steps, and the fast path and device its config records, so that a
        replay plans as the run did."""
        nfe = run.nfe if takes_nfe(run.policy) else None
        return cls(run.suite, run.steerer, params, run.policy, run.nominal, nfe, bool(run.config.get("fast")),
                   run.config.get("device", CPU))


def make_policy(name: str, suite: SuiteSpec, nfe: int | None) -> GenerativePolicy:
    """The named policy for the suite; `nfe` only for a factory that takes it."""
    factory = registry.policy_factory(name)
    if nfe is not None and not takes_nfe(name):
        raise UserError(f"policy '{name}' takes no --nfe (it is a one-step policy)")
    try:
        policy = factory(suite) if nfe is None else factory(suite, nfe=nfe)
    except TypeError as exc:  # `module:attr` naming something that is no factory f(suite)
        raise UserError(f"policy '{name}' is not a policy factory f(suite) -> GenerativePolicy ({exc})") from None
    if not isinstance(policy, GenerativePolicy):
        raise UserError(f"policy '{name}' returned a {type(policy).__name__}, not a GenerativePolicy")
    return policy


def takes_nfe(policy: str) -> bool:
    """Whether the named policy's factory takes sampler steps (a multi-step policy)."""
    try:
        return "nfe" in inspect.signature(registry.policy_factory(policy)).parameters
    except (TypeError, ValueError):  # a builtin without a signature
        return False


class Worker:
    """Task, policy and steerer built once per process and reused for every episode."""

    def __init__(self, recipe: Recipe) -> None:
        self.recipe = recipe
        self.suite = load_suite(recipe.suite_path)
        self.steerer = make_steerer(recipe.steerer, self.suite, recipe.params)
        self.policy_name = recipe.policy or default_policy(self.steerer, self.suite)
        self.policy = make_policy(self.policy_name, self.suite, recipe.nfe)
        if recipe.fast:
            from inspo_bench.policies.fast import accelerate

            self.policy = accelerate(self.policy)
            if isinstance(self.steerer, Accelerable):  # a plug-in steerer may have no compiled code
                self.steerer.accelerate()
        self.device = resolve_device(recipe.device)
        self.policy = place_policy(self.policy, self.device)
        self.task = self.suite.make_task()
        hz = self.suite.horizons
        check_compatible(self.policy, self.task.features, hz.observe, hz.predict, self.task.action_dim,
                         self.suite.name)
        # Compiled graphs (--fast) and an accelerator's kernels and context are made on their first calls:
        # minutes of compiling that no episode's planning times may include.
        self.cold = recipe.fast or self.device.type != CPU

    @property
    def steerer_id(self) -> str:
        """The registered name (aliases resolved), or the `module:Class` the user gave."""
        return self.recipe.steerer if ":" in self.recipe.steerer else self.steerer.name

    def play(self, scene: Scene, observer: EpisodeObserver | None = None) -> EpisodeResult:
        if self.cold:
            self.warm_up(scene)
        return play_episode(self.task, self.policy, self.steerer, scene, self.suite, self.recipe.nominal, observer,
                            self.device)

    def warm_up(self, scene: Scene) -> None:
        """Play the first WARM_UP_CALLS planning calls of `scene` untimed and unrecorded (once per process),
        so that compiling happens there; episodes are independent of what ran before, so outcomes are unchanged."""
        short = replace(self.suite, max_steps=WARM_UP_CALLS * self.suite.horizons.execute)
        play_episode(self.task, self.policy, self.steerer, scene, short, self.recipe.nominal, None, self.device)
        self.cold = False


def run_config(worker: Worker, scene_set: str, scene_seed: int | None) -> dict[str, Any]:
    """The semantic configuration that identifies a run (and its hash)."""
    return {
        "suite": worker.suite.semantic(),
        "scenes": scene_set,
        "steerer": worker.steerer_id,
        "steerer_version": traits(worker.steerer).version,
        "params": worker.steerer.params(),
        "policy": worker.policy_name,
        "checkpoint_sha256": worker.policy.digest,
        "nfe": worker.policy.nfe,
        "nominal": worker.recipe.nominal,
        "scene_seed": scene_seed,
        **task_version_entry(worker.suite.task),
        **({"fast": fast_identity(worker.steerer)} if worker.recipe.fast else {}),  # kernels change rounding
        **({"device": worker.device.type} if worker.device.type != CPU else {}),  # so does another device
    }


def fast_identity(steerer: Any) -> bool | int:
    """A --fast run's mark in its identity: True where --fast is the compiled U-Net alone, the steerer's
    `fast_version` where its own compiled code changed what it plans (so older --fast runs are not resumed)."""
    version = traits(steerer).fast_version
    return True if version == 1 else version


_WORKER: Worker | None = None


def init_worker(recipe: Recipe, threads: int) -> None:
    global _WORKER
    torch.set_num_threads(threads)
    _WORKER = Worker(recipe)


def play_in_worker(scene: Scene) -> EpisodeResult:
    assert _WORKER is not None
    return _WORKER.play(scene)
