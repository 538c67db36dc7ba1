"""The policies a suite ships: `--policy drifting` / `diffusion` / `flow` resolve to its checkpoints."""

from __future__ import annotations

from typing import Any

from inspo_bench.core import registry
from inspo_bench.core.errors import UserError
from inspo_bench.core.spec import SuiteSpec
from inspo_bench.policies.checkpoint import CHECKPOINT_DIR


def shipped(suite: SuiteSpec, name: str, **options: Any) -> Any:
    """The suite's checkpoint called `name`, loaded by the policy kind of that name."""
    if name not in suite.policies:
        raise UserError(f"suite '{suite.name}' ships no '{name}' policy (it has: "
                        f"{', '.join(suite.policies) or 'none'})")
    return registry.policy_kind(name).load(CHECKPOINT_DIR / suite.policies[name], **options)


def drifting(suite: SuiteSpec) -> Any:
    return shipped(suite, "drifting")


def diffusion(suite: SuiteSpec, nfe: int = 100) -> Any:
    return shipped(suite, "diffusion", nfe=nfe)


def flow(suite: SuiteSpec, nfe: int = 10) -> Any:
    return shipped(suite, "flow", nfe=nfe)
