"""The one-step Drifting policy: noise of the chunk's shape in, chunk out, one network call (1 NFE)."""

from __future__ import annotations

from pathlib import Path

import torch

from inspo_bench.policies.checkpoint import load_checkpoint, load_net
from inspo_bench.policies.nets import ConditionalUnet1D
from inspo_bench.policies.normalize import MinMax

FIXED_TIMESTEP = 0


class DriftingPolicy:
    name = "drifting"
    nfe = 1

    def __init__(self, net: ConditionalUnet1D, obs_norm: MinMax, act_norm: MinMax, observe: int, predict: int,
                 action_dim: int, digest: str) -> None:
        self.net, self.obs_norm, self.act_norm = net, obs_norm, act_norm
        self.observe = observe
        self.noise_shape = (predict, action_dim)
        self.digest = digest

    def generate(self, obs: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """The full normalized chunk (training and sampling share this one call)."""
        cond = self.obs_norm.normalize(obs).flatten(1)
        return self.net(noise, torch.full((noise.shape[0],), FIXED_TIMESTEP), cond)

    def sample(self, obs: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """World-unit actions from the current step on (chunk index T_o - 1); differentiable in noise."""
        return self.act_norm.unnormalize(self.generate(obs, noise))[:, self.observe - 1:]

    @staticmethod
    def load(path: Path) -> DriftingPolicy:
        data, digest = load_checkpoint(path)
        cfg = data["config"]
        return DriftingPolicy(load_net(data, path), MinMax.from_state(data["obs_norm"]),
                              MinMax.from_state(data["act_norm"]), cfg["observe"], cfg["predict"],
                              cfg["action_dim"], digest)
