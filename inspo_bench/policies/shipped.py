"""The policies a suite ships: `--policy drifting` / `--policy diffusion` resolve to its checkpoints."""

from __future__ import annotations

from inspo_bench.errors import UserError
from inspo_bench.policies.checkpoint import CHECKPOINT_DIR
from inspo_bench.policies.diffusion import DiffusionPolicy
from inspo_bench.policies.drifting import DriftingPolicy
from inspo_bench.spec import SuiteSpec


def _checkpoint(suite: SuiteSpec, name: str):
    if name not in suite.policies:
        raise UserError(f"suite '{suite.name}' ships no '{name}' policy (it has: "
                        f"{', '.join(suite.policies) or 'none'})")
    return CHECKPOINT_DIR / suite.policies[name]


def drifting(suite: SuiteSpec) -> DriftingPolicy:
    return DriftingPolicy.load(_checkpoint(suite, "drifting"))


def diffusion(suite: SuiteSpec, nfe: int = 100) -> DiffusionPolicy:
    return DiffusionPolicy.load(_checkpoint(suite, "diffusion"), nfe)
