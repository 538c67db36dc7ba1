"""How close a planning call comes to the machine: its dense FLOPs against a measured fp32 GEMM rate.

The bench's *limit* compares INSPO with its own network passes; this compares every method with what
the hardware does on the densest work it has. The peak is a square fp32 matrix product at the thread
count the bench times with (the best of a few repetitions, so a slow spell does not lower it); a call's
FLOPs are what torch's FLOP counter sees in it (matrix products and convolutions, forward and backward;
element-wise work such as GroupNorm or Mish counts nothing), so the fraction is an upper bound on how
much of the call is dense arithmetic.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import flop_registry

from inspo_bench.core.device import CPU_DEVICE, synchronize

GEMM_SIDE = 1024  # a product large enough to run at the BLAS library's full rate on these machines
GEMM_REPS = 5


def gemm_peak_gflops(side: int = GEMM_SIDE, reps: int = GEMM_REPS, device: torch.device = CPU_DEVICE) -> float:
    """The best rate (GFLOP/s) of a side x side fp32 matrix product on the current torch threads (or the
    accelerator's default fp32 matmul, TF32 where torch allows it)."""
    generator = torch.Generator().manual_seed(0)
    a = torch.randn(side, side, generator=generator).to(device)
    b = torch.randn(side, side, generator=generator).to(device)
    torch.mm(a, b)  # the first call pays for thread start-up and packing buffers
    synchronize(device)
    best = float("inf")
    for _ in range(reps):
        tic = time.perf_counter()
        torch.mm(a, b)
        synchronize(device)
        best = min(best, time.perf_counter() - tic)
    return 2.0 * side**3 / best / 1e9


class _FlopCount(TorchDispatchMode):
    """Adds up torch's FLOP formulas (torch.utils.flop_counter's registry: mm, addmm, bmm, convolutions and
    their backward) over every op dispatched. Unlike FlopCounterMode it tracks no modules: the module tracker's
    backward hooks break the guided steerer's torch.autograd.grad."""

    def __init__(self) -> None:
        super().__init__()
        self.total = 0

    def __torch_dispatch__(self, func: Any, types: Any, args: tuple = (), kwargs: dict | None = None) -> Any:
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        formula = flop_registry.get(func._overloadpacket)
        if formula is not None:
            self.total += int(formula(*args, **kwargs, out_val=out))
        return out


def count_flops(call: Callable[[], Any]) -> tuple[Any, int]:
    """(what `call` returns, the dense FLOPs dispatched while it ran)."""
    with _FlopCount() as counter:
        value = call()
    return value, counter.total
