"""The latency benchmark as tables (terminal, Markdown, CSV), a JSON record and a PNG of the scaling curves."""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path
from typing import Any

from inspo_bench.analysis.bench import BenchReport
from inspo_bench.analysis.probes import fast_label
from inspo_bench.report.tables import to_markdown
from inspo_bench.store.identity import FAST_SUFFIX

Rows = tuple[list[str], list[list[str]]]


def latency_rows(report: BenchReport) -> Rows:
    """One row per method (and its --fast row); a --fast row's ratio is to INSPO --fast."""
    eager = report.inspo.timing.median
    fast = next((t.median for t in report.latency if t.label == fast_label(report.inspo.timing.label)), eager)
    header = ["Method", "median ms", "p90 ms", "mean ms", "calls", "INSPO / method", "GFLOP/call", "GFLOP/s",
              "of peak"]
    body = [[t.label, f"{t.median:.1f}", f"{t.p90:.1f}", f"{statistics.fmean(t.ms):.1f}", str(len(t.ms)),
             f"{(fast if t.label.endswith(FAST_SUFFIX) else eager) / t.median:.2f}", f"{t.gflop_per_call:.3f}",
             f"{t.gflops:.1f}", f"{report.peak_fraction(t):.2f}"] for t in report.latency]
    return header, body


def scaling_rows(report: BenchReport) -> Rows:
    header = ["N_p", "median ms", "p90 ms", "limit ms", "efficiency", "mean iterations", "fwd+bwd ms", "fwd ms",
              "GFLOP/s", "of peak"]
    body = [[str(s.np), f"{s.timing.median:.1f}", f"{s.timing.p90:.1f}", f"{s.limit:.1f}", f"{s.efficiency:.2f}",
             f"{s.mean_iterations:.2f}", f"{s.fb_ms:.1f}", f"{s.f_ms:.1f}", f"{s.timing.gflops:.1f}",
             f"{report.peak_fraction(s.timing):.2f}"] for s in report.scaling]
    return header, body


def throughput_rows(report: BenchReport) -> Rows:
    base = report.throughput[0].episodes_per_min if report.throughput else 1.0
    header = ["workers", "episodes", "seconds", "episodes/min", "control steps/s", "speed-up"]
    body = [[str(t.workers), str(t.episodes), f"{t.seconds:.1f}", f"{t.episodes_per_min:.1f}",
             f"{t.control_steps / t.seconds:.1f}", f"{t.episodes_per_min / base:.2f}"] for t in report.throughput]
    return header, body


def summary_lines(report: BenchReport) -> list[str]:
    inspo = report.inspo
    lines = [f"{name}: {value:.2f}" for name, value in report.ratios().items()]
    agreement = report.fast_agreement()
    lines += [f"--fast speed-up of {label}: {value:.2f}x (eager median / --fast median); largest action "
              f"difference from the eager plans {agreement.get(label, float('nan')):.2g}"
              for label, value in report.fast_speedups().items()]
    lines.append(f"INSPO (Np={inspo.np}) limit: {inspo.limit:.1f} ms median "
                 f"(fwd+bwd {inspo.fb_ms:.1f} ms, fwd {inspo.f_ms:.1f} ms, {inspo.mean_iterations:.2f} iterations "
                 f"on average); efficiency {inspo.efficiency:.2f}")
    lines.append(f"dense fp32 GEMM peak ({report.config.threads} torch threads, best of the run): "
                 f"{report.peak_gflops:.1f} GFLOP/s; INSPO per particle: {inspo.fb_flops / 1e6:.1f} MFLOP a "
                 f"forward+backward iteration, {inspo.f_flops / 1e6:.1f} MFLOP a forward-only one; INSPO "
                 f"(Np={inspo.np}) {inspo.timing.gflops:.1f} GFLOP/s, {report.peak_fraction(inspo.timing):.2f} of peak")
    once = report.encode_once
    if once is not None:
        lines.append(f"encoded once: INSPO (Np={report.config.np}, {once.iterations} iterations) "
                     f"{once.image.median:.1f} ms on {report.config.suite} vs {once.state.median:.1f} ms on "
                     f"{once.state_suite} + one encoder pass {once.encode:.1f} ms: ratio {once.ratio:.2f}")
    return lines


def to_json(report: BenchReport) -> dict[str, Any]:
    return {
        "config": {k: list(v) if isinstance(v, tuple) else v for k, v in vars(report.config).items()},
        "machine": report.machine,
        "peak_gflops": report.peak_gflops,
        "latency": {t.label: {"median_ms": t.median, "p90_ms": t.p90, "calls": len(t.ms),
                              "gflop_per_call": t.gflop_per_call, "gflops": t.gflops,
                              "peak_fraction": report.peak_fraction(t)} for t in report.latency},
        "ratios": report.ratios(),
        "fast_speedups": report.fast_speedups(),
        "fast_max_action_difference": report.fast_agreement(),
        "inspo": {"np": report.inspo.np, "limit_ms": report.inspo.limit, "efficiency": report.inspo.efficiency,
                  "fwd_bwd_ms": report.inspo.fb_ms, "fwd_ms": report.inspo.f_ms,
                  "fwd_bwd_flops_per_particle": report.inspo.fb_flops, "fwd_flops_per_particle": report.inspo.f_flops},
        "np_scaling": [{"np": s.np, "median_ms": s.timing.median, "p90_ms": s.timing.p90, "limit_ms": s.limit,
                        "efficiency": s.efficiency, "mean_iterations": s.mean_iterations} for s in report.scaling],
        "throughput": [{"workers": t.workers, "episodes": t.episodes, "seconds": t.seconds,
                        "episodes_per_min": t.episodes_per_min} for t in report.throughput],
        **({} if (once := report.encode_once) is None else {"encode_once": {
            "state_suite": once.state_suite, "iterations": once.iterations, "image_median_ms": once.image.median,
            "state_median_ms": once.state.median, "encoder_median_ms": once.encode, "ratio": once.ratio}}),
    }


def write_files(report: BenchReport, out_dir: Path) -> list[Path]:
    """<suite>_bench.{md,json,png} and one CSV per table under out_dir."""
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = out_dir / f"{report.config.suite}_bench"
    tables = {"latency": latency_rows(report), "np_scaling": scaling_rows(report),
              "throughput": throughput_rows(report)}
    written = []
    for name, (header, body) in tables.items():
        path = stem.with_name(f"{stem.name}_{name}.csv")
        with path.open("w", newline="") as handle:
            csv.writer(handle).writerows([header, *body])
        written.append(path)
    markdown = [f"Machine: {report.machine['cpu']}, {report.machine['host']}, "
                f"{report.machine['torch_threads']} torch threads"
                + (f", networks on {report.machine['device']}" if report.machine.get("device", "cpu") != "cpu" else ""),
                ""]
    for name, (header, body) in tables.items():
        markdown += [f"### {name}", "", to_markdown(header, body), ""]
    markdown += [f"- {line}" for line in summary_lines(report)]
    written.append(_write(stem.with_suffix(".md"), "\n".join(markdown) + "\n"))
    written.append(_write(stem.with_suffix(".json"), json.dumps(to_json(report), indent=1) + "\n"))
    written.append(plot(report, stem.with_suffix(".png")))
    return written


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def plot(report: BenchReport, path: Path) -> Path:
    """Left: INSPO latency and its limit against N_p; right: episode throughput against workers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import ScalarFormatter

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    nps = [s.np for s in report.scaling]
    left.plot(nps, [s.timing.median for s in report.scaling], "o-", label="INSPO median")
    left.plot(nps, [s.timing.p90 for s in report.scaling], "o--", label="INSPO p90")
    left.plot(nps, [s.limit for s in report.scaling], "s:", label="limit (network passes alone)")
    for label, style in (("Guided diffusion (10", "C3"), ("Guided diffusion (100", "C4"), ("Guided flow (10", "C5")):
        median = report.median(label)
        if median is not None:
            left.axhline(median, color=style, lw=1, label=f"{label.split('(')[0].strip()} {label.split('(')[1]} NFE")
    left.set(xscale="log", yscale="log", xlabel="particles N_p", ylabel="ms per control step",
             title=f"{report.config.suite}: planning latency")
    left.set_xticks(nps, [str(n) for n in nps])
    left.yaxis.set_major_formatter(ScalarFormatter())
    left.yaxis.set_minor_formatter(ScalarFormatter())
    left.tick_params(axis="y", which="minor", labelsize=7)
    left.legend(fontsize=8)
    workers = [t.workers for t in report.throughput]
    right.bar([str(w) for w in workers], [t.episodes_per_min for t in report.throughput])
    right.set(xlabel="--workers (1 torch thread each)", ylabel="episodes / min",
              title=f"throughput, INSPO Np={report.config.np}")
    fig.suptitle(report.machine["cpu"], fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
