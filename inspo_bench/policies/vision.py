"""Image encoders for the policies: a GroupNorm ResNet with spatial-softmax keypoints, one per camera.

One network maps a uint8 frame to a small feature vector: crop (random in training, centred in
evaluation, as Diffusion Policy and robomimic do), a ResNet whose widths and depths are configurable
(ResNet-18 is widths 64-512 x 2 blocks; the shipped image policies use a narrower one, see
docs/tasks/pusht.md), then keypoints (the expected image position of each of K learned feature maps)
and a linear layer. GroupNorm, never BatchNorm: batch statistics would differ between one sample and a
population of particles.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn

from inspo_bench.policies.nets import ConditionalUnet1D


@dataclass(frozen=True)
class EncoderConfig:
    crop: int  # square crop side (pixels) taken from the frame
    widths: tuple[int, ...] = (32, 64, 128)
    blocks: tuple[int, ...] = (1, 1, 1)  # residual blocks per stage (ResNet-18: 2, 2, 2, 2)
    keypoints: int = 32
    out_dim: int = 64

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> EncoderConfig:
        return EncoderConfig(int(data["crop"]), tuple(int(v) for v in data["widths"]),
                             tuple(int(v) for v in data["blocks"]), int(data["keypoints"]), int(data["out_dim"]))


RESNET18 = {"widths": (64, 128, 256, 512), "blocks": (2, 2, 2, 2)}


def groups_for(channels: int) -> int:
    return max(1, min(8, channels // 8))


class BasicBlock(nn.Module):
    """ResNet's two 3x3 convolutions with a skip, GroupNorm in place of BatchNorm."""

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.GroupNorm(groups_for(c_out), c_out), nn.ReLU(),
            nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False), nn.GroupNorm(groups_for(c_out), c_out))
        self.skip = nn.Identity() if stride == 1 and c_in == c_out else nn.Sequential(
            nn.Conv2d(c_in, c_out, 1, stride, bias=False), nn.GroupNorm(groups_for(c_out), c_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.body(x) + self.skip(x))


class SpatialSoftmax(nn.Module):
    """(N, C, H, W) -> (N, 2K): the softmax-weighted mean image position of each of K feature maps."""

    def __init__(self, channels: int, keypoints: int) -> None:
        super().__init__()
        self.project = nn.Conv2d(channels, keypoints, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        maps = self.project(x)
        n, k, h, w = maps.shape
        weights = torch.softmax(maps.flatten(2), dim=-1).view(n, k, h, w)
        ys = torch.linspace(-1.0, 1.0, h, dtype=x.dtype, device=x.device)
        xs = torch.linspace(-1.0, 1.0, w, dtype=x.dtype, device=x.device)
        return torch.cat([(weights.sum(2) * xs).sum(-1), (weights.sum(3) * ys).sum(-1)], dim=-1)


def crop(frames: torch.Tensor, size: int, random: bool) -> torch.Tensor:
    """(N, H, W, C) -> (N, size, size, C): one random window per frame, or the centred one."""
    n, h, w = frames.shape[:3]
    if size > h or size > w:
        raise ValueError(f"crop {size} is larger than the {h}x{w} frame")
    if not random:
        top, left = (h - size) // 2, (w - size) // 2
        return frames[:, top:top + size, left:left + size]
    on = frames.device
    tops = torch.randint(0, h - size + 1, (n, 1), device=on)
    lefts = torch.randint(0, w - size + 1, (n, 1), device=on)
    rows = (tops + torch.arange(size, device=on))[:, :, None]  # (N, size, 1)
    cols = (lefts + torch.arange(size, device=on))[:, None, :]  # (N, 1, size)
    return frames[torch.arange(n, device=on)[:, None, None], rows, cols]


class ImageEncoder(nn.Module):
    """uint8 frames (..., H, W, 3) -> features (..., out_dim)."""

    def __init__(self, config: EncoderConfig) -> None:
        super().__init__()
        self.config = config
        widths = config.widths
        stem = widths[0]
        self.stem = nn.Sequential(nn.Conv2d(3, stem, 5, 2, 2, bias=False), nn.GroupNorm(groups_for(stem), stem),
                                  nn.ReLU(), nn.MaxPool2d(3, 2, 1))
        stages: list[nn.Module] = []
        c_in = stem
        for i, (width, count) in enumerate(zip(widths, config.blocks, strict=True)):
            for j in range(count):
                stages.append(BasicBlock(c_in, width, 2 if j == 0 and i > 0 else 1))
                c_in = width
        self.stages = nn.Sequential(*stages)
        self.keypoints = SpatialSoftmax(c_in, config.keypoints)
        self.head = nn.Linear(2 * config.keypoints, config.out_dim)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        lead = frames.shape[:-3]
        flat = crop(frames.reshape(-1, *frames.shape[-3:]), self.config.crop, random=self.training)
        x = flat.permute(0, 3, 1, 2).float() / 127.5 - 1.0
        return self.head(self.keypoints(self.stages(self.stem(x)))).view(*lead, -1)


class VisionUnet(nn.Module):
    """The action U-Net plus one image encoder per image feature and one instruction encoder per language
    feature, trained end to end, saved as one."""

    def __init__(self, unet: ConditionalUnet1D, encoders: Mapping[str, ImageEncoder],
                 instructions: Mapping[str, nn.Module] | None = None) -> None:
        super().__init__()
        self.unet = unet
        self.encoders = nn.ModuleDict(dict(encoders))
        self.instructions = nn.ModuleDict(dict(instructions or {}))

    def forward(self, x: torch.Tensor, timestep: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.unet(x, timestep, cond)

