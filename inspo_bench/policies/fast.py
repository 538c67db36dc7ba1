"""A frozen ConditionalUnet1D's forward pass rewritten as a few large matrix products (`--fast`).

What steering spends its time on is a frozen network's batched forward pass and its vector-Jacobian
product with respect to the noise. oneDNN runs the U-Net's 1-D convolutions over chunks of 16 or fewer
steps as many tiny kernels; here each convolution is one GEMM with batch x length as its M dimension, on
channels-last activations (an im2col copy of the k shifted windows, then the weights as a (k C_in, C_out)
matrix), GroupNorm on the same layout; inductor then fuses each GroupNorm, FiLM and Mish into one loop.
The weights are frozen, so autograd's backward is the input gradient alone: the transposed GEMMs. Same
weights and same arithmetic as the eager network up to float rounding (tested to 1e-5); opt-in per run
because kernels change rounding.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn
from torch.nn import functional

from inspo_bench.core.device import COMPILE_OPTIONS
from inspo_bench.core.errors import UserError
from inspo_bench.policies.nets import ConditionalUnet1D, ConvBlock, FiLMResidualBlock, chunk_padding, through_levels
from inspo_bench.policies.unet import UnetPolicy


def _gemm_weight(conv: nn.Conv1d | nn.ConvTranspose1d) -> torch.Tensor:
    """Conv1d (C_out, C_in, k) -> (k * C_in, C_out), rows ordered (tap, input channel) as `_windows` lays
    them out."""
    weight = conv.weight.detach()
    return weight.permute(2, 1, 0).reshape(-1, weight.shape[0]).contiguous()


def _windows(h: torch.Tensor, kernel: int, stride: int, padding: int) -> torch.Tensor:
    """(B, L, C) -> (B, L_out, k * C): each output step's k input steps side by side (im2col)."""
    padded = functional.pad(h, (0, 0, padding, padding)) if padding else h
    taps = [padded[:, j: j + padded.shape[1] - kernel + 1: stride] for j in range(kernel)]
    return torch.cat(taps, dim=-1)


class Conv(nn.Module):
    """A frozen Conv1d on channels-last activations, as one GEMM."""

    def __init__(self, conv: nn.Conv1d) -> None:
        super().__init__()
        self.kernel, self.stride, self.padding = conv.kernel_size[0], conv.stride[0], conv.padding[0]
        self.register_buffer("weight", _gemm_weight(conv))
        self.register_buffer("bias", conv.bias.detach().clone())

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        cols = h if self.kernel == 1 else _windows(h, self.kernel, self.stride, self.padding)
        return torch.addmm(self.bias, cols.reshape(-1, cols.shape[-1]), self.weight).view(*cols.shape[:2], -1)


class UpConv(nn.Module):
    """A frozen ConvTranspose1d(k = 4, stride 2, padding 1) on channels-last activations: one GEMM gives
    each input step's four taps, and output step 2m is tap 1 of step m plus tap 3 of step m - 1, output
    step 2m + 1 tap 2 of step m plus tap 0 of step m + 1."""

    def __init__(self, conv: nn.ConvTranspose1d) -> None:
        super().__init__()
        if (conv.kernel_size[0], conv.stride[0], conv.padding[0]) != (4, 2, 1):
            raise ValueError("UpConv takes the U-Net's ConvTranspose1d(k=4, stride=2, padding=1) only")
        weight = conv.weight.detach()  # (C_in, C_out, 4)
        self.register_buffer("weight", weight.reshape(weight.shape[0], -1).contiguous())  # (C_in, C_out * 4)
        self.register_buffer("bias", conv.bias.detach().clone())

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        batch, length, _ = h.shape
        taps = (h.reshape(-1, h.shape[-1]) @ self.weight).view(batch, length, -1, 4)
        zero = taps.new_zeros(batch, 1, taps.shape[2])
        even = taps[..., 1] + torch.cat([zero, taps[:, :-1, :, 3]], dim=1)
        odd = taps[..., 2] + torch.cat([taps[:, 1:, :, 0], zero], dim=1)
        return torch.stack([even, odd], dim=2).reshape(batch, 2 * length, -1) + self.bias


class GroupNormMish(nn.Module):
    """GroupNorm then Mish on channels-last activations (B, L, C)."""

    def __init__(self, norm: nn.GroupNorm) -> None:
        super().__init__()
        self.groups, self.eps = norm.num_groups, norm.eps
        self.register_buffer("weight", norm.weight.detach().clone())
        self.register_buffer("bias", norm.bias.detach().clone())

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        batch, length, channels = h.shape
        grouped = h.view(batch, length, self.groups, channels // self.groups)
        var, mean = torch.var_mean(grouped, dim=(1, 3), keepdim=True, correction=0)
        normed = ((grouped - mean) * torch.rsqrt(var + self.eps)).view(batch, length, channels)
        return functional.mish(torch.addcmul(self.bias, normed, self.weight))


class Block(nn.Module):
    def __init__(self, block: ConvBlock) -> None:
        super().__init__()
        conv, norm, _ = block
        self.conv, self.norm = Conv(conv), GroupNormMish(norm)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return self.norm(self.conv(h))


class Residual(nn.Module):
    def __init__(self, block: FiLMResidualBlock) -> None:
        super().__init__()
        self.first, self.second, self.film = Block(block.first), Block(block.second), block.film
        self.skip = Conv(block.skip) if isinstance(block.skip, nn.Conv1d) else None

    def forward(self, h: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        scale, shift = self.film(film)[:, None, :].chunk(2, dim=-1)
        out = self.second(torch.addcmul(shift, self.first(h), scale))
        return out + (h if self.skip is None else self.skip(h))


class FastUnet(nn.Module):
    """The same function as the ConditionalUnet1D it is built from, x (B, T, A), timestep (B,), cond (B, C)
    -> (B, T, A), for a frozen network only (no weight gradients)."""

    def __init__(self, net: ConditionalUnet1D) -> None:
        super().__init__()
        self.step_embed = net.step_embed
        self.down = nn.ModuleList(
            nn.ModuleList([Residual(b1), Residual(b2), Conv(down) if isinstance(down, nn.Conv1d) else nn.Identity()])
            for b1, b2, down in net.down)
        self.mid = nn.ModuleList(Residual(b) for b in net.mid)
        self.up = nn.ModuleList(nn.ModuleList([Residual(b1), Residual(b2), UpConv(up)]) for b1, b2, up in net.up)
        self.head = nn.Sequential(Block(net.head[0]), Conv(net.head[1]))
        self.requires_grad_(False)
        self.eval()

    def forward(self, x: torch.Tensor, timestep: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        film = torch.cat([self.step_embed(timestep), cond], dim=-1)
        length, pad = x.shape[1], chunk_padding(x.shape[1], len(self.down))
        h = torch.cat([x, x[:, -1:].expand(-1, pad, -1)], dim=1) if pad else x
        return self.head(through_levels(self, h, film, channels=-1))[:, :length]


# The compiled graph's wrapper in C++ rather than Python, for its ~80 kernel and GEMM calls a pass: 7-8% off a
# batch-32 pass, measured interleaved by benchmarks/fast_unet.py (docs/latency.md).


def accelerate(policy: Any, compile_net: bool = True) -> Any:
    """The policy with its U-Net replaced by the GEMM form, compiled by inductor for the shapes it meets
    (each batch size and grad mode compiles once per process, then hits torch's on-disk cache) unless
    `compile_net` is off; a policy without a U-Net is refused in one line."""
    net = policy.net if isinstance(policy, UnetPolicy) else None
    inner = dict(net.named_children()).get("unet") if isinstance(net, torch.nn.Module) else None
    owner, name, unet = (net, "unet", inner) if isinstance(inner, ConditionalUnet1D) else (policy, "net", net)
    if not isinstance(unet, ConditionalUnet1D):
        raise UserError(f"--fast: policy '{type(policy).__name__}' has no ConditionalUnet1D to accelerate")
    fast = FastUnet(unet)
    setattr(owner, name, torch.compile(fast, dynamic=False, options=COMPILE_OPTIONS) if compile_net else fast)
    return policy
