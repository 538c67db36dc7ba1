"""Flow matching (rectified flow): the network predicts the velocity of the straight path from noise to a
demonstrated chunk, and sampling integrates it with Euler steps, 10 by default (pi0.5's setting).

Path x_s = (1 - s) noise + s chunk, s in [0, 1], velocity chunk - noise. Sampling starts from the noise
argument and is deterministic, so a chunk is a function of (observation, noise) for every NFE. As a
GuidablePolicy each step predicts the clean chunk x_s + (1 - s) v and moves the velocity against the cost's
gradient, scaled by the guidance strength and the remaining noise level (1 - s), the counterpart of
Diffusion Policy's guided epsilon.
"""

from __future__ import annotations

from typing import Any

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.policy import Guide, PolicySpec
from inspo_bench.policies.normalize import MinMax
from inspo_bench.policies.unet import UnetPolicy

TIME_SCALE = 100.0  # s in [0, 1] enters the U-Net's timestep embedding as s * 100, the diffusion steps' range


class FlowPolicy(UnetPolicy):
    kind = "flow"

    def __init__(self, net: torch.nn.Module, obs_norm: MinMax, act_norm: MinMax, spec: PolicySpec, digest: str,
                 net_config: dict[str, Any], nfe: int = 10) -> None:
        super().__init__(net, obs_norm, act_norm, spec, digest, net_config)
        if isinstance(nfe, bool) or not isinstance(nfe, int) or nfe < 1:
            raise UserError(f"--nfe must be a positive integer, got {nfe}")
        self.nfe = nfe
        self.noise_shape = self.chunk_shape

    def velocity(self, x: torch.Tensor, s: float, cond: torch.Tensor) -> torch.Tensor:
        return self.net(x, torch.full((x.shape[0],), s * TIME_SCALE, device=x.device), cond)

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        return self._integrate(cond, noise, None)

    def sample_guided(self, cond: torch.Tensor, noise: torch.Tensor, guide: Guide) -> torch.Tensor:
        return self._integrate(cond, noise, guide)

    def _integrate(self, cond: torch.Tensor, noise: torch.Tensor, guide: Guide | None) -> torch.Tensor:
        cond = self.expand(cond, len(noise))
        x, ds = noise, 1.0 / self.nfe
        for i in range(self.nfe):
            s = i * ds
            v = self.velocity(x, s, cond) if guide is None else self._guided_velocity(x, s, cond, guide)
            x = x + ds * v
        return self.to_world(x.clamp(-1.0, 1.0))  # the normalized action range, as Diffusion Policy clips

    def _guided_velocity(self, x: torch.Tensor, s: float, cond: torch.Tensor, guide: Guide) -> torch.Tensor:
        """v' = v - strength (1 - s) grad_x c(x + (1 - s) v)."""
        with torch.enable_grad():  # the guide differentiates its cost through the network
            x = x.detach().requires_grad_(True)
            v = self.velocity(x, s, cond)
            grad = guide.gradient(x, self.to_world(x + (1.0 - s) * v))
        if grad is None:
            return v.detach()
        return (v - guide.strength * (1.0 - s) * grad).detach()

    def loss(self, cond: torch.Tensor, target: torch.Tensor, options: object) -> torch.Tensor:
        """Velocity regression at a uniformly drawn point of the straight path."""
        s = torch.rand(len(target), device=target.device)
        noise = torch.randn_like(target)
        x = (1.0 - s)[:, None, None] * noise + s[:, None, None] * target
        return torch.nn.functional.mse_loss(self.net(x, s * TIME_SCALE, cond), target - noise)
