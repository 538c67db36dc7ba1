"""Differentiable, batched prediction of the Push-T agent's path for action chunks.

The agent is a kinematic disc driven by semi-implicit Euler PD tracking (kp 100, kv 20, 10 substeps
of 0.01 s per action). That recurrence is linear and time-invariant, so every substep position is a
fixed linear function of the start position, start velocity and the chunk's targets. The response
matrices are computed once; a rollout is then one matmul, batched over particles and differentiable.
"""

from __future__ import annotations

import numpy as np
import torch

from inspo_bench.tasks.pusht.sim import DT, KP, KV, SUBSTEPS


def _response(horizon: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Substep positions' coefficients on p0, v0 and each target, by running the recurrence exactly."""
    n = horizon * SUBSTEPS
    # Columns: p0, v0, target_0 .. target_{T-1}; p and v are tracked as coefficient vectors.
    p = np.zeros(2 + horizon)
    v = np.zeros(2 + horizon)
    p[0], v[1] = 1.0, 1.0
    rows = np.zeros((n, 2 + horizon))
    for k in range(n):
        target = np.zeros(2 + horizon)
        target[2 + k // SUBSTEPS] = 1.0
        v = v + DT * (KP * (target - p) - KV * v)
        p = p + DT * v
        rows[k] = p
    return rows[:, 0], rows[:, 1], rows[:, 2:]


class AgentRollout:
    """positions = rollout(pos, vel, actions): (..., 2), (..., 2), (..., T, 2) -> (..., T, SUBSTEPS, 2)."""

    def __init__(self, horizon: int, dtype: torch.dtype = torch.float32) -> None:
        c_pos, c_vel, c_act = _response(horizon)
        self.horizon = horizon
        self.c_pos = torch.as_tensor(c_pos, dtype=dtype)
        self.c_vel = torch.as_tensor(c_vel, dtype=dtype)
        self.c_act = torch.as_tensor(c_act, dtype=dtype)

    def __call__(self, pos: torch.Tensor, vel: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        horizon = actions.shape[-2]
        if horizon > self.horizon:
            raise ValueError(f"chunk of {horizon} actions exceeds the rollout horizon {self.horizon}")
        n = horizon * SUBSTEPS
        c_act = self.c_act[:n, :horizon].to(actions)
        path = (
            self.c_pos[:n, None].to(actions) * pos[..., None, :]
            + self.c_vel[:n, None].to(actions) * vel[..., None, :]
            + torch.einsum("nt,...td->...nd", c_act, actions)
        )
        return path.reshape(*path.shape[:-2], horizon, SUBSTEPS, 2)
