"""ConditionalUnet1D in the style of Diffusion Policy: FiLM-conditioned residual 1-D conv blocks.

The same backbone serves the Drifting policy (called once, timestep fixed) and the diffusion policy
(called at every denoising step), so the comparison between them is fair.
"""

from __future__ import annotations

import itertools
import math

import torch
from torch import nn


class TimestepEmbedding(nn.Module):
    """Sinusoidal features of the (diffusion) timestep followed by a small MLP."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim
        self.mlp = nn.Sequential(nn.Linear(dim, dim * 4), nn.Mish(), nn.Linear(dim * 4, dim))

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / (half - 1))
        angles = t.float()[:, None] * freqs[None]
        return self.mlp(torch.cat([angles.sin(), angles.cos()], dim=-1))


class ConvBlock(nn.Sequential):
    def __init__(self, c_in: int, c_out: int, kernel: int, groups: int) -> None:
        super().__init__(nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2), nn.GroupNorm(groups, c_out), nn.Mish())


class FiLMResidualBlock(nn.Module):
    """Two conv blocks; the condition scales and shifts the first block's output per channel."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel: int, groups: int) -> None:
        super().__init__()
        self.first = ConvBlock(c_in, c_out, kernel, groups)
        self.second = ConvBlock(c_out, c_out, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, shift = self.film(cond)[:, :, None].chunk(2, dim=1)
        h = self.first(x) * scale + shift
        return self.second(h) + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """x (B, T, A), timestep (B,), global condition (B, C) -> (B, T, A)."""

    def __init__(self, action_dim: int, cond_dim: int, down_dims: tuple[int, ...] = (64, 128, 256),
                 step_embed_dim: int = 64, kernel: int = 5, groups: int = 8) -> None:
        super().__init__()
        self.step_embed = TimestepEmbedding(step_embed_dim)
        film_dim = step_embed_dim + cond_dim
        dims = [action_dim, *down_dims]
        pairs = list(itertools.pairwise(dims))
        self.down = nn.ModuleList()
        for i, (c_in, c_out) in enumerate(pairs):
            last = i == len(pairs) - 1
            self.down.append(nn.ModuleList([
                FiLMResidualBlock(c_in, c_out, film_dim, kernel, groups),
                FiLMResidualBlock(c_out, c_out, film_dim, kernel, groups),
                nn.Conv1d(c_out, c_out, 3, stride=2, padding=1) if not last else nn.Identity()]))
        mid = down_dims[-1]
        self.mid = nn.ModuleList([FiLMResidualBlock(mid, mid, film_dim, kernel, groups) for _ in range(2)])
        self.up = nn.ModuleList()
        for c_in, c_out in reversed(pairs[1:]):  # every level that was downsampled is upsampled again
            self.up.append(nn.ModuleList([
                FiLMResidualBlock(c_out * 2, c_in, film_dim, kernel, groups),
                FiLMResidualBlock(c_in, c_in, film_dim, kernel, groups),
                nn.ConvTranspose1d(c_in, c_in, 4, stride=2, padding=1)]))
        self.head = nn.Sequential(ConvBlock(down_dims[0], down_dims[0], kernel, groups),
                                  nn.Conv1d(down_dims[0], action_dim, 1))

    def forward(self, x: torch.Tensor, timestep: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        film = torch.cat([self.step_embed(timestep), cond], dim=-1)
        length, pad = x.shape[1], chunk_padding(x.shape[1], len(self.down))
        h = nn.functional.pad(x.transpose(1, 2), (0, pad), mode="replicate") if pad else x.transpose(1, 2)
        return self.head(through_levels(self, h, film, channels=1))[..., :length].transpose(1, 2)


def chunk_padding(length: int, levels: int) -> int:
    """Each downsampling halves the chunk: one whose length the halvings do not divide (LIBERO's 10) is
    padded with this many copies of its last action and cropped again (a length they divide gets none)."""
    return -length % 2 ** (levels - 1)


def through_levels(net: nn.Module, h: torch.Tensor, film: torch.Tensor, channels: int) -> torch.Tensor:
    """The U-Net's descent, middle and ascent (skips joined on dimension `channels`) over activations h,
    for ConditionalUnet1D (channels first) and its channels-last GEMM form alike (fast.py)."""
    skips = []
    for block1, block2, downsample in net.down:
        h = block2(block1(h, film), film)
        skips.append(h)
        h = downsample(h)
    for block in net.mid:
        h = block(h, film)
    for block1, block2, upsample in net.up:
        h = torch.cat([h, skips.pop()], dim=channels)
        h = upsample(block2(block1(h, film), film))
    return h
