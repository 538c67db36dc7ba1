"""The drifting loss learns a conditional bimodal distribution: both modes, at the right place per condition.

The same training with positives pooled across the batch (every group attracted to every
observation's demonstration) must fail the per-condition check: that is the variant DESIGN.md warns of.
Where only a minority of conditions is bimodal, batch-wide normalisation collapses those conditions
between their modes and per-group normalisation keeps both.
"""

from __future__ import annotations

import pytest
import torch
from torch import nn

from inspo_bench.policies.drifting_loss import drifting_loss

MODES_Y = (-0.6, 0.6)


def _demo(cond: torch.Tensor) -> torch.Tensor:
    """x sits at 0.6 * condition, y at one of two modes chosen at random."""
    y = torch.tensor(MODES_Y)[torch.randint(0, 2, (len(cond),))]
    return torch.stack([0.6 * cond, y], dim=-1) + 0.03 * torch.randn(len(cond), 2)


def _train(pooled: bool, steps: int = 700, batch: int = 32, group: int = 8) -> nn.Module:
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(3, 128), nn.Mish(), nn.Linear(128, 128), nn.Mish(), nn.Linear(128, 2))
    optim = torch.optim.Adam(net.parameters(), lr=2e-3)
    for _ in range(steps):
        cond = torch.randint(0, 2, (batch,)).float() * 2 - 1
        pos = _demo(cond)[:, None]  # (B, 1, 2): each observation's one demonstrated sample
        if pooled:
            pos = pos.transpose(0, 1).expand(batch, batch, 2)
        noise = torch.randn(batch * group, 2)
        gen = net(torch.cat([noise, cond.repeat_interleave(group)[:, None]], -1)).view(batch, group, 2)
        loss = drifting_loss(gen, pos)
        optim.zero_grad()
        loss.backward()
        optim.step()
    return net


def _modes_ok(net: nn.Module) -> bool:
    with torch.no_grad():
        for c in (-1.0, 1.0):
            out = net(torch.cat([torch.randn(400, 2), torch.full((400, 1), c)], -1))
            right_place = ((out[:, 0] - 0.6 * c).abs() < 0.25).float().mean()
            upper = ((out[:, 1] - MODES_Y[1]).abs() < 0.25).float().mean()
            lower = ((out[:, 1] - MODES_Y[0]).abs() < 0.25).float().mean()
            if right_place < 0.9 or not (0.25 < upper < 0.75) or not (0.25 < lower < 0.75) or upper + lower < 0.75:
                return False
    return True


def test_drifting_learns_both_modes_for_each_condition() -> None:
    assert _modes_ok(_train(pooled=False))


def test_pooled_positives_variant_fails_the_same_check() -> None:
    assert not _modes_ok(_train(pooled=True))


def _train_rare_choice(per_group: bool, steps: int = 1500, batch: int = 64, group: int = 8) -> nn.Module:
    """Conditions c in [-1, 1]: above 0.5 the demonstrations choose y = -0.6 or 0.6, elsewhere y = 0."""
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(3, 128), nn.Mish(), nn.Linear(128, 128), nn.Mish(), nn.Linear(128, 2))
    optim = torch.optim.Adam(net.parameters(), lr=2e-3)
    for _ in range(steps):
        cond = torch.rand(batch) * 2 - 1
        choice = torch.tensor(MODES_Y)[torch.randint(0, 2, (batch, 4))]
        y = torch.where(cond[:, None] > 0.5, choice, torch.zeros(batch, 4))
        pos = torch.stack([0.6 * cond[:, None].expand(batch, 4), y], -1) + 0.01 * torch.randn(batch, 4, 2)
        gen = net(torch.cat([torch.randn(batch * group, 2), cond.repeat_interleave(group)[:, None]], -1))
        loss = drifting_loss(gen.view(batch, group, 2), pos, per_group=per_group)
        optim.zero_grad()
        loss.backward()
        optim.step()
    return net


def _both_modes_at(net: nn.Module, cond: float) -> bool:
    with torch.no_grad():
        y = net(torch.cat([torch.randn(400, 2), torch.full((400, 1), cond)], -1))[:, 1]
    shares = [float(((y - mode).abs() < 0.25).float().mean()) for mode in MODES_Y]
    return min(shares) > 0.25


@pytest.mark.slow  # about a minute of training
def test_per_group_normalisation_keeps_a_rare_choice_that_batch_normalisation_collapses() -> None:
    assert _both_modes_at(_train_rare_choice(per_group=True), 0.9)
    assert not _both_modes_at(_train_rare_choice(per_group=False), 0.9)


def test_loss_gradient_moves_samples_towards_their_positives() -> None:
    torch.manual_seed(1)
    pos = torch.randn(4, 1, 6)
    gen = (pos + 2.0 + 0.1 * torch.randn(4, 8, 6)).requires_grad_(True)
    drifting_loss(gen, pos).backward()
    moved = gen - 0.5 * gen.grad
    assert ((moved - pos).norm(dim=-1) < (gen - pos).norm(dim=-1)).float().mean() > 0.9
