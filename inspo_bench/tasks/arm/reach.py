"""The arm's reach as a planning limit: keep the predicted end effector where the rollout model holds.

Near full stretch (the eef about 0.89 m from the Panda's shoulder with the gripper pointing down) the arm
stops following OSC_POSE commands: the wrist no longer turns as told, so the first-order rollout model
predicts a motion the arm does not make. The limit is planned like a constraint but never judged: being
far from the shoulder is no violation, only a place where the plan cannot be trusted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from inspo_bench.errors import UserError
from inspo_bench.tasks.arm.sim import ArmSim

SHOULDER = "robot0_link2"  # the Panda's second joint: its distance to the eef measures the arm's stretch


@dataclass(frozen=True)
class ReachLimit:
    """The predicted eef (the first xyz of a feature vector) within `max_reach` metres of the shoulder."""

    shoulder: torch.Tensor
    max_reach: float

    def violation(self, features: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        del margin  # the suite's reach is already where the model stops holding; no extra margin on top
        return torch.linalg.vector_norm(features[..., 0:3] - self.shoulder.to(features), dim=-1) - self.max_reach


def shoulder_of(sim: ArmSim) -> np.ndarray:
    """Where the shoulder joint sits in the world (fixed: the joints before it only turn about it)."""
    return sim.body_pos(sim.env.sim.model.body_name2id(SHOULDER))


def reach_limit(sim: ArmSim, max_reach: float | None) -> ReachLimit | None:
    """The suite's `max_reach` option (metres, or absent for no limit) as a limit for `sim`'s arm."""
    if max_reach is None:
        return None
    try:
        reach = float(max_reach)
    except (TypeError, ValueError):
        raise UserError(f"max_reach must be a number of metres, not {max_reach!r}") from None
    if not 0.0 < reach < 2.0:
        raise UserError(f"max_reach must be between 0 and 2 m from the shoulder, not {reach}")
    return ReachLimit(torch.as_tensor(shoulder_of(sim), dtype=torch.float32), reach)
