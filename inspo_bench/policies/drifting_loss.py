"""The drifting loss (Deng et al. 2026), conditional form: one group per observation.

Each group holds G generated samples and its positives (the demonstrated chunk). A drift field moves
every generated sample towards the positives and away from the other generated samples; it is
anti-symmetric by construction, so it vanishes when the generated distribution matches the data.
Kernel exp(-d / tau) on plain L2 distances normalised by their batch-wide mean, self-pairs masked,
affinities normalised by a softmax over targets and one over generated samples combined by their
geometric mean. For each tau the field is divided by its batch RMS and the fields are summed; the
loss is the MSE between the samples and the stop-gradient goal `sample + field`, computed in fp32.
"""

from __future__ import annotations

import torch

TEMPERATURES = (0.02, 0.05, 0.2)
SELF_MASK = 100.0  # added to normalised self-distances: their kernel weight becomes ~0


def _pairwise(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    sq = (x * x).sum(-1)[:, :, None] + (y * y).sum(-1)[:, None, :] - 2.0 * x @ y.transpose(1, 2)
    return sq.clamp(min=1e-8).sqrt()


@torch.no_grad()
def drift_goal(gen: torch.Tensor, pos: torch.Tensor, temperatures: tuple[float, ...] = TEMPERATURES,
               per_group: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """gen (B, G, S), pos (B, P, S) -> (goal, scale): the goal for each generated sample, in scaled units.

    `per_group` normalises distances by each group's own mean and each force by its group's RMS instead
    of the batch's: where most groups are nearly deterministic, a group that should be multimodal but has
    collapsed between its modes sees its positives far away in batch units, and its field vanishes."""
    n_gen, dim = gen.shape[1], gen.shape[2]
    targets = torch.cat([gen, pos], dim=1)  # negatives (the generated samples) first, then positives
    dist = _pairwise(gen, targets)  # (B, G, G + P)
    scale = (dist.mean(dim=(1, 2), keepdim=True) if per_group else dist.mean()).clamp(min=1e-3)
    coord_scale = (scale / dim**0.5).clamp(min=1e-3)
    x, y = gen / coord_scale, targets / coord_scale
    dist = dist / scale
    dist[:, :, :n_gen] += SELF_MASK * torch.eye(n_gen, device=gen.device)
    field = torch.zeros_like(x)
    for tau in temperatures:
        logits = -dist / tau
        affinity = (logits.softmax(dim=-1) * logits.softmax(dim=-2)).clamp(min=1e-6).sqrt()
        neg, positive = affinity[:, :, :n_gen], affinity[:, :, n_gen:]
        # Repulsion is weighted by the attraction mass and vice versa: this keeps V anti-symmetric.
        coeff = torch.cat([-neg * positive.sum(-1, keepdim=True), positive * neg.sum(-1, keepdim=True)], dim=-1)
        force = coeff @ y - coeff.sum(-1, keepdim=True) * x
        rms = force.pow(2).mean(dim=(1, 2), keepdim=True) if per_group else force.pow(2).mean()
        field += force / rms.clamp(min=1e-8).sqrt()
    return x + field, coord_scale


def drifting_loss(gen: torch.Tensor, pos: torch.Tensor, temperatures: tuple[float, ...] = TEMPERATURES,
                  per_group: bool = False) -> torch.Tensor:
    """Scalar loss for generated samples gen (B, G, S) and positives pos (B, P, S).

    The goal is expressed in data units and the error divided by the batch's mean scale, so a group
    normalised by its own scale pulls as far as its own drift, no farther."""
    gen, pos = gen.float(), pos.float()
    goal, coord_scale = drift_goal(gen.detach(), pos, temperatures, per_group)
    return ((gen - goal * coord_scale) / coord_scale.mean()).pow(2).mean()
