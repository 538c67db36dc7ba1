"""Diffusion Policy: DDPM (epsilon prediction, clipped samples), 100 steps or a 10-step DDIM sampler.

With DDPM the sampler's whole stochastic input (the start noise and every step's noise) is the noise
argument, so a chunk is a deterministic function of (observation, noise) for every NFE. As a
GuidablePolicy it lets a guide move the predicted noise at every denoising step.
"""

from __future__ import annotations

import math
from typing import Any

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.policy import Guide, PolicySpec
from inspo_bench.policies.normalize import MinMax
from inspo_bench.policies.schedule import Schedule
from inspo_bench.policies.unet import UnetPolicy


class DiffusionPolicy(UnetPolicy):
    kind = "diffusion"

    def __init__(self, net: torch.nn.Module, obs_norm: MinMax, act_norm: MinMax, spec: PolicySpec, digest: str,
                 net_config: dict[str, Any], nfe: int = 100) -> None:
        super().__init__(net, obs_norm, act_norm, spec, digest, net_config)
        self.schedule = Schedule()
        if isinstance(nfe, bool) or not isinstance(nfe, int) or nfe < 1 or self.schedule.steps % nfe:
            raise UserError(f"--nfe must divide {self.schedule.steps}, got {nfe}")
        self.nfe = nfe
        self.ddpm = nfe == self.schedule.steps  # full DDPM; fewer steps use deterministic DDIM
        self.noise_shape = (nfe + 1, *self.chunk_shape) if self.ddpm else self.chunk_shape

    def eps(self, x: torch.Tensor, t: int, cond: torch.Tensor) -> torch.Tensor:
        return self.net(x, torch.full((x.shape[0],), t, device=x.device), cond)

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        return self._denoise(cond, noise, None)

    def sample_guided(self, cond: torch.Tensor, noise: torch.Tensor, guide: Guide) -> torch.Tensor:
        return self._denoise(cond, noise, guide)

    def _denoise(self, cond: torch.Tensor, noise: torch.Tensor, guide: Guide | None) -> torch.Tensor:
        cond = self.expand(cond, len(noise))
        steps = self.schedule.timesteps(self.nfe)
        x = noise[:, 0] if self.ddpm else noise
        for i, t in enumerate(steps):
            eps = self.eps(x, t, cond) if guide is None else self._guided_eps(x, t, cond, guide)
            if self.ddpm:
                x = self.schedule.ddpm_step(x, eps, t, noise[:, i + 1])
            else:
                x = self.schedule.ddim_step(x, eps, t, steps[i + 1] if i + 1 < len(steps) else -1)
        return self.to_world(x)

    def _guided_eps(self, x: torch.Tensor, t: int, cond: torch.Tensor, guide: Guide) -> torch.Tensor:
        """eps' = eps + strength sqrt(1 - abar_t) grad_x c(x0_hat), x0_hat Tweedie's clipped estimate."""
        with torch.enable_grad():  # the guide differentiates its cost through the network
            x = x.detach().requires_grad_(True)
            eps = self.eps(x, t, cond)
            grad = guide.gradient(x, self.to_world(self.schedule.predict_x0(x, eps, t)))
        if grad is None:
            return eps.detach()
        return (eps + guide.strength * math.sqrt(1 - float(self.schedule.abar[t])) * grad).detach()

    def loss(self, cond: torch.Tensor, target: torch.Tensor, options: object) -> torch.Tensor:
        """Epsilon prediction at a uniformly drawn timestep."""
        t = torch.randint(0, self.schedule.steps, (len(target),), device=target.device)
        noise = torch.randn_like(target)
        return torch.nn.functional.mse_loss(self.net(self.schedule.add_noise(target, noise, t).float(), t, cond), noise)
