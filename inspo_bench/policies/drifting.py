"""The one-step Drifting policy: noise of the chunk's shape in, chunk out, one network call (1 NFE)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.policies.drifting_loss import TEMPERATURES, drifting_loss
from inspo_bench.policies.unet import UnetPolicy

FIXED_TIMESTEP = 0
GROUPINGS = ("timestep", "chunk")
SCALES = ("batch", "group")


@dataclass(frozen=True)
class DriftingOptions:
    group: int = 8  # G: generated chunks per observation
    grouping: str = "timestep"  # one drift group per (observation, timestep), or per observation ("chunk")
    positives: int = 1  # P: the window's own chunk, and those of the nearest P - 1 other demonstrations
    scale: str = "batch"  # distances and forces normalised over the batch, or per group ("group")
    temperatures: tuple[float, ...] = TEMPERATURES  # the kernel widths, in units of the mean distance

    def __post_init__(self) -> None:
        taus = self.temperatures
        if not isinstance(taus, list | tuple) or not taus or not all(
                isinstance(t, int | float) and not isinstance(t, bool) and t > 0 for t in taus):
            raise UserError(f"drifting temperatures must be a non-empty list of positive numbers, got {taus!r}")
        object.__setattr__(self, "temperatures", tuple(float(t) for t in taus))
        if self.group < 2 or self.grouping not in GROUPINGS or self.positives < 1 or self.scale not in SCALES:
            raise UserError(f"drifting needs --group >= 2, --grouping {'|'.join(GROUPINGS)}, --positives >= 1 and "
                            f"scale {'|'.join(SCALES)}, got {self.group}, '{self.grouping}', {self.positives}, "
                            f"'{self.scale}'")


class DriftingPolicy(UnetPolicy):
    kind = "drifting"
    TrainOptions = DriftingOptions
    nfe = 1

    @property
    def noise_shape(self) -> tuple[int, int]:
        return self.chunk_shape

    def generate(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """The full normalized chunk (training and sampling share this one call)."""
        steps = torch.full((noise.shape[0],), FIXED_TIMESTEP, device=noise.device)
        return self.net(noise, steps, self.expand(cond, len(noise)))

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """World-unit actions from the current step on; differentiable in the noise."""
        return self.to_world(self.generate(cond, noise))

    def loss(self, cond: torch.Tensor, target: torch.Tensor, options: DriftingOptions) -> torch.Tensor:
        """The drifting loss with G generated chunks per observation; target (B, T, A) is the demonstrated
        chunk, (B, P, T, A) the P positives of each observation (neighbours.py)."""
        positives = target if target.dim() == 4 else target[:, None]
        g, (batch, p, steps, dim) = options.group, positives.shape
        noise = torch.randn(batch * g, steps, dim, device=cond.device)
        gen = self.generate(cond.repeat_interleave(g, 0), noise).view(batch, g, steps, dim)
        kernel = {"temperatures": options.temperatures, "per_group": options.scale == "group"}
        if options.grouping == "timestep":
            return drifting_loss(gen.permute(0, 2, 1, 3).reshape(-1, g, dim),
                                 positives.permute(0, 2, 1, 3).reshape(-1, p, dim), **kernel)
        return drifting_loss(gen.flatten(2), positives.flatten(2), **kernel)
