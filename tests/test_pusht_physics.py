"""The differentiable rollout and the expert's replica must agree with the real simulator."""

from __future__ import annotations

import numpy as np
import torch

from inspo_bench.tasks.pusht.rollout import AgentRollout
from inspo_bench.tasks.pusht.sim import PushTSim


def _warmed_sim(seed: int) -> PushTSim:
    sim = PushTSim()
    sim.env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        sim.step(rng.uniform(50, 450, 2))  # a moving agent: non-zero start velocity
    return sim


def test_rollout_matches_simulator_agent_path_on_random_chunks() -> None:
    rollout64, rollout32 = AgentRollout(16, torch.float64), AgentRollout(16)
    for seed in range(5):
        sim = _warmed_sim(seed)
        pos, vel = sim.agent_pos, sim.agent_vel
        chunk = np.random.default_rng(100 + seed).uniform(0, 512, (16, 2))
        true_path = np.concatenate([sim.step(a) for a in chunk])
        pred64 = rollout64(torch.tensor(pos), torch.tensor(vel), torch.tensor(chunk)[None])[0]
        pred32 = rollout32(torch.tensor(pos).float(), torch.tensor(vel).float(), torch.tensor(chunk).float()[None])[0]
        assert pred64.shape == (16, 10, 2)
        assert np.abs(pred64.reshape(-1, 2).numpy() - true_path).max() < 1e-6
        assert np.abs(pred32.reshape(-1, 2).numpy() - true_path).max() < 0.01  # sub-pixel in float32


def test_rollout_is_batched_and_differentiable() -> None:
    rollout = AgentRollout(16)
    actions = torch.full((4, 8, 2), 200.0, requires_grad=True)
    path = rollout(torch.zeros(2), torch.zeros(2), actions)
    assert path.shape == (4, 8, 10, 2)
    path[..., -1, :].sum().backward()
    assert actions.grad is not None and torch.isfinite(actions.grad).all() and actions.grad.abs().sum() > 0


def _drive_both(real: PushTSim, replica: PushTSim, seed: int) -> float:
    rng = np.random.default_rng(seed)
    block = real.block_pose[:2]
    for _ in range(30):
        target = block + rng.normal(0, 40, 2)
        real.step(target)
        replica.drive(target)
    return float(np.abs(replica.state_vector() - real.state_vector()).max())


def _teleported_replica(real: PushTSim) -> PushTSim:
    replica = PushTSim(traced=False)
    replica.set_state(np.array([10.0, 10.0]), np.zeros(2), np.array([300.0, 300.0, 1.0]))
    for _ in range(5):
        replica.drive(np.array([300.0, 300.0]))  # leave contacts behind in the replica
    replica.set_state(real.agent_pos, real.agent_vel, real.block_pose)
    np.testing.assert_array_equal(replica.state_vector(), real.state_vector())
    return replica


def test_replica_matches_env_after_teleport() -> None:
    """Regression: stale contact arbiters and angle-after-position both broke the replica once."""
    fresh = PushTSim()
    fresh.env.reset(seed=7)  # no contact history in the real env: the replica is exact
    assert _drive_both(fresh, _teleported_replica(fresh), 3) < 1e-9
    warmed = _warmed_sim(7)  # the real env's cached contacts cannot be copied: sub-pixel only
    assert _drive_both(warmed, _teleported_replica(warmed), 3) < 0.5
