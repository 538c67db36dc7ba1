"""Where the --fast U-Net's batch-32 pass goes, and the variants measured against it, in one process.

    python benchmarks/fast_unet.py [--suite pusht] [--batch 32] [--threads 2] [--rounds 10] [--onnx]
                                   [--inductor-variants] [--gemm-libraries]

Times, interleaved (every variant once per round, so a slow spell hits them all), the forward pass without
gradients and the forward + noise-gradient pass of:
- `shipped`: policies/fast.py as `--fast` compiles it (C++ wrapper);
- `python wrapper`: the same graph with inductor's default Python wrapper;
- `per-channel GroupNorm`: group statistics as per-(batch, channel) sums over the length, then over each
  group's channels (a layout inductor vectorizes along the channels), C++ wrapper;
with `--onnx`, the eager U-Net's forward pass exported to ONNX and run by ONNX Runtime (forward only: it has
no noise gradient; needs `pip install onnxruntime onnx==1.17.0`, neither a dependency of the project);
with `--inductor-variants`, inductor's C++ GEMM template (max-autotune) for both passes and weight freezing for
the forward;
then the pass's GEMMs alone (their shapes recorded from one eager pass, replayed back to back), which bound
what any element-wise work could give back. Prints medians, GFLOP/s and the fraction of the dense fp32 GEMM
peak measured in the same process; with `--gemm-libraries`, then each of the forward's GEMM shapes through
torch's BLAS (MKL) and through oneDNN.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch
from torch.nn import functional
from torch.utils._python_dispatch import TorchDispatchMode

from inspo_bench.analysis.roofline import count_flops, gemm_peak_gflops
from inspo_bench.core.spec import load_suite
from inspo_bench.policies import fast
from inspo_bench.policies.shipped import drifting

GEMMS = (torch.ops.aten.addmm.default, torch.ops.aten.mm.default)


class PerChannelGroupNormMish(fast.GroupNormMish):
    """The alternative: sums over the length per (batch, channel), then over the group's channels."""

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        centred = h - self._group_mean(h)
        scale = torch.rsqrt(self._group_mean(centred * centred) + self.eps) * self.weight
        return functional.mish(torch.addcmul(self.bias, centred, scale))

    def _group_mean(self, h: torch.Tensor) -> torch.Tensor:
        batch, length, channels = h.shape
        per_group = channels // self.groups
        sums = h.sum(dim=1).view(batch, self.groups, per_group).sum(dim=-1)
        return (sums / (length * per_group)).repeat_interleave(per_group, dim=1)[:, None]


class GemmRecorder(TorchDispatchMode):
    """Keeps a copy of every GEMM's arguments that runs under it."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[tuple[Any, list[Any]]] = []

    def __torch_dispatch__(self, func: Any, types: Any, args: Any = (), kwargs: Any = None) -> Any:
        if func in GEMMS:
            self.calls.append((func, [a.detach().clone() if isinstance(a, torch.Tensor) else a for a in args]))
        return func(*args, **(kwargs or {}))


def build(unet: Any, norm: type[fast.GroupNormMish], options: dict[str, Any]) -> Any:
    """The fast U-Net with every fused norm run as `norm` (a subclass with its own forward, same buffers)."""
    net = fast.FastUnet(unet)
    for module in net.modules():
        if isinstance(module, fast.GroupNormMish):
            module.__class__ = norm
    return torch.compile(net, dynamic=False, options=options)


def passes(net: Any, x: torch.Tensor, t: torch.Tensor, c: torch.Tensor) -> dict[str, Callable[[], Any]]:
    def forward() -> Any:
        with torch.no_grad():
            return net(x, t, c)

    def forward_backward() -> Any:
        noise = x.clone().requires_grad_(True)
        return torch.autograd.grad(net(noise, t, c).pow(2).sum(), noise)

    return {"forward": forward, "forward+backward": forward_backward}


def onnx_forward(unet: Any, x: torch.Tensor, t: torch.Tensor, c: torch.Tensor, threads: int) -> Callable[[], Any]:
    """The eager U-Net's forward pass as an ONNX Runtime session (static shapes, every graph optimization)."""
    import io

    import onnxruntime

    buffer = io.BytesIO()
    torch.onnx.export(unet, (x, t, c), buffer, dynamo=False, input_names=["x", "t", "c"])
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads, options.inter_op_num_threads = threads, 1
    options.graph_optimization_level = onnxruntime.GraphOptimizationLevel.ORT_ENABLE_ALL
    session = onnxruntime.InferenceSession(buffer.getvalue(), options, providers=["CPUExecutionProvider"])
    feeds = {"x": x.numpy(), "t": t.numpy(), "c": c.numpy()}
    return lambda: torch.from_numpy(session.run(None, feeds)[0])


def median_ms(fn: Callable[[], Any], calls: int) -> float:
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        fn()
        times.append(1e3 * (time.perf_counter() - start))
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="pusht")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--onnx", action="store_true", help="also ONNX Runtime's forward pass")
    parser.add_argument("--inductor-variants", action="store_true", help="also max-autotune and weight freezing")
    parser.add_argument("--gemm-libraries", action="store_true", help="also the forward's GEMMs: MKL against oneDNN")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    policy = drifting(load_suite(args.suite))
    unet = policy.net.unet if hasattr(policy.net, "unet") else policy.net
    generator = torch.Generator().manual_seed(0)
    x = torch.randn(args.batch, *policy.noise_shape, generator=generator)
    t = torch.zeros(args.batch, dtype=torch.long)
    c = torch.randn(args.batch, unet.down[0][0].film[1].in_features - unet.step_embed.dim, generator=generator)
    variants = {"shipped": build(unet, fast.GroupNormMish, fast.COMPILE_OPTIONS),
                "python wrapper": build(unet, fast.GroupNormMish, {}),
                "per-channel GroupNorm": build(unet, PerChannelGroupNormMish, fast.COMPILE_OPTIONS)}
    eager = passes(fast.FastUnet(unet), x, t, c)
    flops = {kind: count_flops(fn)[1] for kind, fn in eager.items()}
    timed = {(name, kind): fn for name, net in variants.items() for kind, fn in passes(net, x, t, c).items()}
    if args.inductor_variants:
        autotuned = build(unet, fast.GroupNormMish, {**fast.COMPILE_OPTIONS, "max_autotune": True,
                                                     "max_autotune_gemm_backends": "CPP,ATEN"})
        timed |= {("max-autotune C++ GEMMs", kind): fn for kind, fn in passes(autotuned, x, t, c).items()}
        frozen = build(unet, fast.GroupNormMish, {**fast.COMPILE_OPTIONS, "freezing": True})
        timed["weight freezing", "forward"] = passes(frozen, x, t, c)["forward"]
    if args.onnx:
        timed["onnx runtime", "forward"] = onnx_forward(unet, x, t, c, args.threads)
        with torch.no_grad():
            reference = unet(x, t, c)
        print(f"onnx runtime against the eager U-Net: largest difference "
              f"{(timed['onnx runtime', 'forward']() - reference).abs().max().item():.1e}")
    for key, fn in timed.items():  # compile (or load from torch's cache) and warm up
        for _ in range(3):
            fn()
        print(f"ready: {key[0]}, {key[1]}", flush=True)
    gemms = {}
    for kind, fn in eager.items():
        recorder = GemmRecorder()
        with recorder:
            fn()
        gemms[kind] = recorder.calls
    for kind, calls in gemms.items():
        timed["GEMMs alone", kind] = lambda calls=calls: [f(*a) for f, a in calls]
    peak = gemm_peak_gflops()
    samples: dict[tuple[str, str], list[float]] = {key: [] for key in timed}
    for _ in range(args.rounds):
        for key, fn in timed.items():
            samples[key].append(median_ms(fn, 10))
    peak = max(peak, gemm_peak_gflops())
    print(f"\nbatch {args.batch}, {args.threads} threads, fp32 GEMM peak {peak:.1f} GFLOP/s; "
          f"GFLOP a pass: forward {flops['forward'] / 1e9:.3f}, "
          f"forward+backward {flops['forward+backward'] / 1e9:.3f}; "
          f"GEMMs a pass: forward {len(gemms['forward'])}, forward+backward {len(gemms['forward+backward'])}")
    print(f"{'variant':24s} {'pass':18s} {'median ms':>10s} {'GFLOP/s':>8s} {'of peak':>8s}")
    for (name, kind), values in samples.items():
        ms = statistics.median(values)
        rate = flops[kind] / ms / 1e6
        print(f"{name:24s} {kind:18s} {ms:10.2f} {rate:8.1f} {rate / peak:8.2f}")
    if args.gemm_libraries:
        compare_libraries(gemms["forward"])


def compare_libraries(calls: list[tuple[Any, list[Any]]]) -> None:
    """Each distinct GEMM shape of the pass through torch.mm (MKL) and oneDNN's linear, medians of 50."""
    shapes: dict[tuple[tuple[int, ...], tuple[int, ...]], int] = {}
    for func, args in calls:
        a, w = args[1:3] if func is torch.ops.aten.addmm.default else args[:2]
        shapes[tuple(a.shape), tuple(w.shape)] = shapes.get((tuple(a.shape), tuple(w.shape)), 0) + 1
    totals = {"MKL": 0.0, "oneDNN": 0.0}
    print(f"\n{'A':>12s} {'B':>12s} {'count':>5s} {'MKL us':>8s} {'oneDNN us':>9s}")
    for (a_shape, w_shape), count in shapes.items():
        a, w = torch.randn(a_shape), torch.randn(w_shape)
        dense_a, dense_w = a.to_mkldnn(), w.t().contiguous().to_mkldnn()
        mkl = 1e3 * median_ms(lambda a=a, w=w: torch.mm(a, w), 50)
        onednn = 1e3 * median_ms(lambda a=dense_a, w=dense_w: torch._C._nn.mkldnn_linear(a, w, None), 50)
        totals["MKL"] += count * mkl
        totals["oneDNN"] += count * onednn
        print(f"{a_shape!s:>12s} {w_shape!s:>12s} {count:5d} {mkl:8.1f} {onednn:9.1f}")
    print("the forward's GEMMs: " + ", ".join(f"{name} {us / 1e3:.2f} ms" for name, us in totals.items()))


if __name__ == "__main__":
    main()
