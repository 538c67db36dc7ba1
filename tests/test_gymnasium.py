"""The suites as Gymnasium environments: Gymnasium's own checker, exact replays of stored episodes, the
per-step cost, and our planner driven from an outside loop giving the outcomes of `inspo-bench run`."""

from __future__ import annotations

import sqlite3
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from inspo_bench.core.errors import UserError
from inspo_bench.core.spec import list_suites
from inspo_bench.core.steerer import Plan, PlanContext
from inspo_bench.engine.worker import EPISODE_THREADS, Recipe, Worker
from inspo_bench.envs import ENV_IDS, ChunkedPolicy, SuiteEnv, env_id
from inspo_bench.store.scenestore import frozen_scenes
from tests.libero_gate import needs_libero

SUITES = [path.stem for path in list_suites()]
LIBERO = [name for name in SUITES if name.startswith("libero")]
# One suite per task and observation kind in the default run; their twins (same task, other scene count or
# cameras) and LIBERO's heavy renderers with -m slow, so that the default run keeps few simulators in memory.
QUICK = ["smoke", "pusht", "pusht_image", "can", "lift"]


@pytest.mark.parametrize("suite", [s if s in QUICK else pytest.param(s, marks=pytest.mark.slow)
                                   for s in SUITES if s not in LIBERO])
def test_gymnasiums_checker_passes_on_every_suite(suite: str) -> None:
    _check(suite)


@needs_libero
@pytest.mark.slow
@pytest.mark.parametrize("suite", LIBERO)
def test_gymnasiums_checker_passes_on_the_libero_suites(suite: str) -> None:
    _check(suite)


def _check(suite: str) -> None:
    assert env_id(suite) in ENV_IDS
    env = gym.make(env_id(suite), render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # advice only (unbounded state boxes, unnormalized Push-T pixels)
        check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.close()


class _Actions:
    """Records the actions an episode executes (an EpisodeObserver)."""

    def __init__(self, execute: int) -> None:
        self.execute, self.actions = execute, []

    def planned(self, ctx: PlanContext, plan: Plan) -> None:
        self.actions.extend(plan.actions[: self.execute])

    def stepped(self, env_step: int, outcome: object) -> None:
        pass


def _stored(db: Path) -> list[tuple[int, float, float, int]]:
    with sqlite3.connect(db) as conn:
        return conn.execute("SELECT scene_index, score, task_score, violation_steps FROM episodes "
                            "WHERE status = 'done' ORDER BY scene_index").fetchall()


def test_stepping_a_stored_episodes_actions_reproduces_its_score_and_violating_steps(cli, isolated: Path) -> None:
    db = isolated / "runs.db"
    code, _, err = cli("run", "--suite", "pusht", "--steerer", "none", "--scenes", "1", "--db", f"sqlite:///{db}")
    assert code == 0, err
    [(scene, score, task_score, violating)] = _stored(db)
    assert violating > 0  # the unsteered policy breaks the constraint: the replay must count the same steps
    worker = Worker(Recipe("pusht", "none"))
    recorder = _Actions(worker.suite.horizons.execute)
    torch.set_num_threads(EPISODE_THREADS)
    played = worker.play(frozen_scenes(worker.suite)[0][scene], observer=recorder)
    assert (played.score, played.violation_steps) == (score, violating)  # the replay is the stored episode

    env = gym.make(env_id("pusht"), scene=scene)
    env.reset(seed=0)
    steps = counted = 0
    for action in recorder.actions[: played.steps]:
        _, _, terminated, truncated, info = env.step(action)
        steps, counted = steps + 1, counted + info["violated"]
        assert (info["cost"] > 0) == info["violated"]  # the cost is positive exactly on violating steps
    assert (steps, counted, info["task_score"], info["score"]) == (played.steps, violating, task_score, score)
    assert terminated or truncated


def test_the_cost_still_measures_overlap_when_constraints_are_off() -> None:
    env = gym.make(env_id("pusht"), constraints=False)
    env.reset(seed=0)
    worker = Worker(Recipe("pusht", "none"))
    recorder = _Actions(worker.suite.horizons.execute)
    worker.play(frozen_scenes(worker.suite)[0][0], observer=recorder)
    infos = [env.step(action)[4] for action in recorder.actions[:300]]
    assert not any(info["violated"] for info in infos)
    assert any(info["cost"] > 0 for info in infos)  # scene 0's unsteered path crosses a region (19 steps)


def test_our_steered_planner_in_an_outside_loop_gives_the_runs_outcomes(cli, isolated: Path) -> None:
    db = isolated / "runs.db"
    code, _, err = cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "8", "--db", f"sqlite:///{db}")
    assert code == 0, err
    stored = _stored(db)
    env = gym.make(env_id("smoke"))
    policy = ChunkedPolicy(env, "inspo", {"np": 8})
    for scene, score, task_score, violating in stored:
        obs, _ = env.reset(seed=0, options={"scene": scene})
        policy.reset()
        counted, done = 0, False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            counted += info["violated"]
            done = terminated or truncated
        assert (info["score"], info["task_score"], counted) == (score, task_score, violating)
    assert len(stored) == 2


def test_bad_environment_input_is_a_user_error() -> None:
    env = gym.make(env_id("smoke"))
    with pytest.raises(UserError, match="unknown reset options"):
        env.reset(options={"scenes": 1})
    with pytest.raises(UserError, match="non-negative"):
        env.reset(options={"scene": -1})
    with pytest.raises(UserError, match="frozen scenes"):
        env.reset(options={"scene": 99})
    with pytest.raises(UserError, match="render_mode"):
        SuiteEnv("smoke", render_mode="human")
    with pytest.raises(UserError, match="reset the environment"):
        ChunkedPolicy(gym.make(env_id("smoke")), "none").reset()


@pytest.mark.parametrize("block", [0, 1])
def test_the_documented_examples_run(block: int, capsys: pytest.CaptureFixture[str]) -> None:
    text = (Path(__file__).resolve().parents[1] / "docs" / "gymnasium.md").read_text()
    code = text.split("```python\n")[1 + block].split("```")[0]
    exec(compile(code, f"docs/gymnasium.md block {block + 1}", "exec"), {})
    assert "score" in capsys.readouterr().out
