"""Diffusion Policy: DDPM (epsilon prediction, clipped samples), 100 steps or a 10-step DDIM sampler.

With DDPM the sampler's whole stochastic input (the start noise and every step's noise) is the noise
argument, so a chunk is a deterministic function of (observation, noise) for every NFE. `guidance`
lets a steerer change the predicted noise at every denoising step.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch

from inspo_bench.errors import UserError
from inspo_bench.policies.checkpoint import load_checkpoint, load_net
from inspo_bench.policies.nets import ConditionalUnet1D
from inspo_bench.policies.normalize import MinMax
from inspo_bench.policies.schedule import Schedule

# guidance(x_t, eps, t) -> eps': called at every denoising step with normalized tensors.
Guidance = Callable[[torch.Tensor, torch.Tensor, int], torch.Tensor]


class DiffusionPolicy:
    name = "diffusion"

    def __init__(self, net: ConditionalUnet1D, obs_norm: MinMax, act_norm: MinMax, observe: int, predict: int,
                 action_dim: int, digest: str, nfe: int = 100) -> None:
        self.schedule = Schedule()
        if nfe < 1 or self.schedule.steps % nfe:
            raise UserError(f"--nfe must divide {self.schedule.steps}, got {nfe}")
        self.net, self.obs_norm, self.act_norm = net, obs_norm, act_norm
        self.observe, self.nfe, self.digest = observe, nfe, digest
        self.ddpm = nfe == self.schedule.steps  # full DDPM; fewer steps use deterministic DDIM
        chunk = (predict, action_dim)
        self.noise_shape = (nfe + 1, *chunk) if self.ddpm else chunk

    def eps(self, x: torch.Tensor, t: int, cond: torch.Tensor) -> torch.Tensor:
        return self.net(x, torch.full((x.shape[0],), t), cond)

    def to_world(self, chunk: torch.Tensor) -> torch.Tensor:
        """Normalized full chunk -> world-unit actions from the current step on."""
        return self.act_norm.unnormalize(chunk)[:, self.observe - 1:]

    def sample(self, obs: torch.Tensor, noise: torch.Tensor, guidance: Guidance | None = None) -> torch.Tensor:
        cond = self.obs_norm.normalize(obs).flatten(1)
        steps = self.schedule.timesteps(self.nfe)
        x = noise[:, 0] if self.ddpm else noise
        for i, t in enumerate(steps):
            if guidance is None:
                eps = self.eps(x, t, cond)
            else:
                with torch.enable_grad():  # guidance differentiates its cost through the network
                    x = x.detach().requires_grad_(True)
                    eps = guidance(x, self.eps(x, t, cond), t)
                x = x.detach()
            if self.ddpm:
                x = self.schedule.ddpm_step(x, eps, t, noise[:, i + 1])
            else:
                x = self.schedule.ddim_step(x, eps, t, steps[i + 1] if i + 1 < len(steps) else -1)
        return self.to_world(x)

    @staticmethod
    def load(path: Path, nfe: int = 100) -> DiffusionPolicy:
        data, digest = load_checkpoint(path)
        cfg = data["config"]
        return DiffusionPolicy(load_net(data, path), MinMax.from_state(data["obs_norm"]),
                               MinMax.from_state(data["act_norm"]), cfg["observe"], cfg["predict"],
                               cfg["action_dim"], digest, nfe)
