"""The one-step Drifting policy: noise of the chunk's shape in, chunk out, one network call (1 NFE)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from inspo_bench.errors import UserError
from inspo_bench.policies.drifting_loss import drifting_loss
from inspo_bench.policies.unet import UnetPolicy

FIXED_TIMESTEP = 0
GROUPINGS = ("timestep", "chunk")


@dataclass(frozen=True)
class DriftingOptions:
    group: int = 8  # G: generated chunks per observation
    grouping: str = "timestep"  # one drift group per (observation, timestep), or per observation ("chunk")

    def __post_init__(self) -> None:
        if self.group < 2 or self.grouping not in GROUPINGS:
            raise UserError(f"drifting needs --group >= 2 and --grouping {'|'.join(GROUPINGS)}, got "
                            f"{self.group}, '{self.grouping}'")


class DriftingPolicy(UnetPolicy):
    kind = "drifting"
    TrainOptions = DriftingOptions
    nfe = 1

    @property
    def noise_shape(self) -> tuple[int, int]:
        return self.chunk_shape

    def generate(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """The full normalized chunk (training and sampling share this one call)."""
        return self.net(noise, torch.full((noise.shape[0],), FIXED_TIMESTEP), self.expand(cond, len(noise)))

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """World-unit actions from the current step on; differentiable in the noise."""
        return self.to_world(self.generate(cond, noise))

    def loss(self, cond: torch.Tensor, target: torch.Tensor, options: DriftingOptions) -> torch.Tensor:
        """The drifting loss with G generated chunks per observation, the demonstrated one as the positive."""
        g, batch = options.group, len(target)
        gen = self.generate(cond.repeat_interleave(g, 0), torch.randn(batch * g, *target.shape[1:]))
        gen = gen.view(batch, g, *target.shape[1:])
        if options.grouping == "timestep":
            dim = target.shape[2]
            return drifting_loss(gen.permute(0, 2, 1, 3).reshape(-1, g, dim), target.reshape(-1, 1, dim))
        return drifting_loss(gen.flatten(2), target.flatten(1)[:, None])
