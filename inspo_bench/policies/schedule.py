"""DDPM noise schedule (squaredcos_cap_v2, 100 training steps) with DDPM and DDIM samplers."""

from __future__ import annotations

import math

import torch

TRAIN_STEPS = 100


def squaredcos_cap_v2(steps: int = TRAIN_STEPS, max_beta: float = 0.999) -> torch.Tensor:
    def abar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    return torch.tensor([min(1 - abar((i + 1) / steps) / abar(i / steps), max_beta) for i in range(steps)],
                        dtype=torch.float64)


class Schedule:
    """alpha-bar table and the per-step updates; `x0` is always clipped to [-1, 1] (clip_sample)."""

    def __init__(self, steps: int = TRAIN_STEPS) -> None:
        self.steps = steps
        self.betas = squaredcos_cap_v2(steps)
        self.alphas = 1.0 - self.betas
        self.abar = torch.cumprod(self.alphas, 0)

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        abar = self.abar.to(x0)[t].view(-1, *([1] * (x0.dim() - 1)))
        return abar.sqrt() * x0 + (1 - abar).sqrt() * noise

    def timesteps(self, nfe: int) -> list[int]:
        """The denoising timesteps for `nfe` steps, evenly spaced, descending."""
        if nfe == self.steps:
            return list(range(self.steps - 1, -1, -1))
        stride = self.steps // nfe
        return [i * stride for i in range(nfe)][::-1]

    def predict_x0(self, x: torch.Tensor, eps: torch.Tensor, t: int) -> torch.Tensor:
        abar = float(self.abar[t])
        return ((x - math.sqrt(1 - abar) * eps) / math.sqrt(abar)).clamp(-1.0, 1.0)

    def ddpm_step(self, x: torch.Tensor, eps: torch.Tensor, t: int, noise: torch.Tensor) -> torch.Tensor:
        """Posterior mean from the clipped x0 plus 'fixed small' variance noise (none at t = 0)."""
        abar, beta = float(self.abar[t]), float(self.betas[t])
        abar_prev = float(self.abar[t - 1]) if t > 0 else 1.0
        x0 = self.predict_x0(x, eps, t)
        mean = (math.sqrt(abar_prev) * beta / (1 - abar)) * x0 + \
            (math.sqrt(float(self.alphas[t])) * (1 - abar_prev) / (1 - abar)) * x
        if t == 0:
            return mean
        variance = max((1 - abar_prev) / (1 - abar) * beta, 1e-20)
        return mean + math.sqrt(variance) * noise

    def ddim_step(self, x: torch.Tensor, eps: torch.Tensor, t: int, t_prev: int) -> torch.Tensor:
        """Deterministic DDIM (eta 0) from t to t_prev (t_prev < 0 means the clean sample)."""
        abar = float(self.abar[t])
        x0 = self.predict_x0(x, eps, t)
        if t_prev < 0:
            return x0
        eps = (x - math.sqrt(abar) * x0) / math.sqrt(1 - abar)  # consistent with the clipped x0
        abar_prev = float(self.abar[t_prev])
        return math.sqrt(abar_prev) * x0 + math.sqrt(1 - abar_prev) * eps
