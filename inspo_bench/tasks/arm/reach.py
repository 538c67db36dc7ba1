"""The arm's reach as a planning limit: keep the predicted end effector where the rollout model holds.

Near full stretch (the eef about 0.89 m from the Panda's shoulder with the gripper pointing down) the arm
stops following OSC_POSE commands: the wrist no longer turns as told, so the first-order rollout model
predicts a motion the arm does not make. The limit is planned like a constraint but never judged: being
far from the shoulder is no violation, only a place where the plan cannot be trusted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.tasks.arm.sim import ArmSim

SHOULDER = "robot0_link2"  # the Panda's second joint: its distance to the eef measures the arm's stretch
ROUNDING = 1e-3  # m: what a limit set to a predicted distance adds, so that float32 rounding never breaks it


@dataclass(frozen=True)
class ReachLimit:
    """The predicted eef (the first xyz of a feature vector) within `max_reach` metres of the shoulder."""

    shoulder: torch.Tensor
    max_reach: float

    def violation(self, features: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        del margin  # the suite's reach is already where the model stops holding; no extra margin on top
        return self.distance(features[..., 0:3]) - self.max_reach

    def distance(self, points: torch.Tensor) -> torch.Tensor:
        return torch.linalg.vector_norm(points - self.shoulder.to(points), dim=-1)

    def allowing(self, path: torch.Tensor) -> ReachLimit:
        """This limit, widened to take in `path` (T, 3): where the arm already goes if it holds still, so that
        an arm out beyond the reach (a step the model did not foresee) can still plan a feasible chunk and the
        other constraints still tell its plans apart; it may come back in but go no farther."""
        farthest = float(self.distance(path).max()) + ROUNDING
        return self if farthest <= self.max_reach else replace(self, max_reach=farthest)


def parse_reach(value: object, task: str) -> float | None:
    """The suite's `max_reach` option: metres from the shoulder, or absent (None) for no limit; errors name `task`."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or not 0.0 < value < 2.0:
        raise UserError(f"{task}: max_reach must be a number of metres between 0 and 2 from the shoulder, "
                        f"not {value!r}")
    return float(value)


def shoulder_of(sim: ArmSim) -> np.ndarray:
    """Where the shoulder joint sits in the world (fixed: the joints before it only turn about it)."""
    return sim.body_pos(sim.env.sim.model.body_name2id(SHOULDER))


def reach_limit(sim: ArmSim, max_reach: float) -> ReachLimit:
    return ReachLimit(torch.as_tensor(shoulder_of(sim), dtype=torch.float32), max_reach)
