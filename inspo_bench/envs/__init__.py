"""Every shipped suite as a Gymnasium environment, `inspo_bench/<suite>-v0`, registered on import.

    import gymnasium as gym
    import inspo_bench.envs
    env = gym.make("inspo_bench/pusht-v0", scene=3)          # frozen scene 3
    env = gym.make("inspo_bench/can-v0", scene_seed=101)     # generated scene set 101, scene 0

The LIBERO-Spatial suites are registered only where the [libero] extra is installed. `ChunkedPolicy` lets an
outside loop ask one of our steered planners for actions (docs/gymnasium.md).
"""

from __future__ import annotations

import gymnasium as gym

from inspo_bench.core.spec import list_suites, load_suite
from inspo_bench.envs.chunked import ChunkedPolicy
from inspo_bench.envs.suite_env import SuiteEnv

NAMESPACE = "inspo_bench"
ENTRY_POINT = "inspo_bench.envs.suite_env:SuiteEnv"


def env_id(suite: str) -> str:
    return f"{NAMESPACE}/{suite}-v0"


def installed_suites() -> list[str]:
    """The shipped suites whose task can run here (LIBERO's only with its extra)."""
    from inspo_bench.tasks.libero_spatial import libero

    names = [path.stem for path in list_suites()]
    return [name for name in names if load_suite(name).task != "libero_spatial" or libero.available()]


def register_all() -> list[str]:
    """Register every installed suite once; returns their ids."""
    ids = []
    for suite in installed_suites():
        if env_id(suite) not in gym.registry:
            gym.register(id=env_id(suite), entry_point=ENTRY_POINT, kwargs={"suite": suite})
        ids.append(env_id(suite))
    return ids


ENV_IDS = register_all()

__all__ = ["ENV_IDS", "ChunkedPolicy", "SuiteEnv", "env_id", "register_all"]
