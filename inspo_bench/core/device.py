"""Where the networks compute (`--device cpu|cuda`): policy, rollout model, cost and steerers move there; the
simulator stays on the CPU, and each planning call moves its observation over once and its chunk back once.

Noise is drawn on the CPU from the episode's generator and then moved, so every device sees the same noise."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import torch

from inspo_bench.core.errors import UserError

CPU = "cpu"
CPU_DEVICE = torch.device(CPU)


def resolve_device(name: str) -> torch.device:
    """`cpu`, `cuda` or `cuda:N`, checked against what this machine's torch can reach (one-line errors)."""
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        raise UserError(f"--device must be cpu, cuda or cuda:N, got '{name}'") from None
    if device.type not in ("cpu", "cuda"):
        raise UserError(f"--device must be cpu, cuda or cuda:N, got '{name}'")
    if device.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise UserError(f"--device {name}: this torch ({torch.__version__}) sees no CUDA device here")
        if (device.index or 0) >= count:
            raise UserError(f"--device {name}: there are only {count} CUDA device(s) (cuda:0..cuda:{count - 1})")
    return device


def synchronize(device: torch.device) -> None:
    """Wait for the device's queued work (a timer around an accelerator's call must): nothing on the CPU."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def device_name(device: torch.device) -> str:
    """`cpu`, or the accelerator's name (`cuda:0 (NVIDIA H100 80GB HBM3)`), for a benchmark's machine record."""
    return CPU if device.type == CPU else f"{device} ({torch.cuda.get_device_name(device)})"


def place_policy(policy: Any, device: torch.device) -> Any:
    """The policy on `device` (as it is on the CPU); a policy that cannot move is a one-line error."""
    if device.type == CPU:
        return policy
    if not isinstance(policy, Movable):
        raise UserError(f"--device {device}: policy '{type(policy).__name__}' has no .to(device)")
    return policy.to(device)


@runtime_checkable
class Movable(Protocol):
    """A policy that can move its networks to another device (`--device`)."""

    def to(self, device: torch.device) -> Any: ...


COMPILE_OPTIONS = {"cpp_wrapper": True}  # torch.compile options of every --fast graph (policy and INSPO)
