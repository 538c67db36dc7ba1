"""The latency benchmark: replay is deterministic, the limit arithmetic is right, every output is written."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from inspo_bench.analysis.bench import BenchConfig, compared_methods, run_benchmark, stage_count
from inspo_bench.analysis.probes import Timing, limit_ms, percentile, record, replay
from inspo_bench.analysis.roofline import count_flops, gemm_peak_gflops
from inspo_bench.core.spec import load_suite
from inspo_bench.engine.worker import Recipe, Worker
from inspo_bench.report import benchmark


def test_percentile_interpolates() -> None:
    assert percentile([1.0, 2.0, 3.0, 4.0, 5.0], 50) == 3.0
    assert percentile([0.0, 10.0], 90) == pytest.approx(9.0)
    assert percentile([7.0], 90) == 7.0


def test_flop_counter_counts_a_matrix_product() -> None:
    a, b = torch.ones(64, 32), torch.ones(32, 16)
    product, flops = count_flops(lambda: a @ b)
    assert flops == 2 * 64 * 32 * 16 and product.shape == (64, 16)
    assert gemm_peak_gflops(side=128, reps=2) > 0


def test_fast_speedups_pair_each_method_with_its_fast_row() -> None:
    from inspo_bench.analysis.bench import BenchReport, InspoScaling

    rows = [Timing("Drifting (1 NFE)", [4.0, 6.0], [], actions=[np.zeros((2, 2)), np.ones((2, 2))]),
            Timing("Drifting (1 NFE) --fast", [2.0, 3.0], [], actions=[np.zeros((2, 2)), np.full((2, 2), 1.5)]),
            Timing("INSPO (Np=32)", [40.0], [{"iterations": 2}])]
    inspo = InspoScaling(32, rows[2], 10.0, 5.0)
    report = BenchReport(BenchConfig(), {}, rows, inspo, [inspo], [])
    assert report.fast_speedups() == {"Drifting (1 NFE)": 2.0}
    assert report.fast_agreement() == {"Drifting (1 NFE)": 0.5}
    assert report.median("Drifting") == 5.0  # the eager row, listed first, is what the ratios use


def test_methods_keeps_the_named_rows_and_always_inspo() -> None:
    kept = compared_methods(BenchConfig(methods=("guided-10", "drifting")))
    assert [m.key for m in kept] == ["drifting", "guided-10", "inspo"]
    assert len(compared_methods(BenchConfig())) == 8
    assert stage_count(BenchConfig(methods=("drifting",), np_sweep=(32,), workers=(1,), fast=True)) == \
        3 + 3 * (2 + 2 + 1) + 1  # record, peak, count; per pass 2 methods, 2 fast rows, 1 probe; 1 throughput


def test_limit_counts_backward_passes_only_for_steps_taken() -> None:
    timing = Timing("INSPO", [30.0, 50.0], [{"iterations": 2}, {"iterations": 4}])
    assert limit_ms(timing, fb_ms=10.0, f_ms=4.0) == [14.0, 34.0]


@pytest.fixture(scope="module")
def recorded() -> list:
    return record("smoke", 1, 3)


def test_replay_gives_the_same_plans_twice(recorded: list) -> None:
    worker = Worker(Recipe(str(load_suite("smoke").path), "inspo", {"np": 4}))
    first = [plan.actions for _, plan in replay(worker, recorded)]
    second = [plan.actions for _, plan in replay(worker, recorded)]
    assert len(first) == 3
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow  # about 3 minutes: every method recorded, replayed and timed
def test_benchmark_runs_and_writes_every_file(tmp_path: Path) -> None:
    config = BenchConfig(suite="smoke", scenes=1, steps=2, reps=1, warmup=0, np=4, np_sweep=(2, 4),
                         workers=(1,), throughput_scenes=1)
    stages: list[str] = []
    report = run_benchmark(config, stages.append)
    assert len(report.latency) == 7 and all(len(t.ms) == 2 and min(t.ms) > 0 for t in report.latency)
    assert [s.np for s in report.scaling] == [2, 4] and report.scaling[1] is report.inspo
    assert report.inspo.efficiency > 0 and report.inspo.limit > 0
    assert set(report.ratios()) == {"INSPO / guided-10", "INSPO / guided-100", "INSPO / diffusion-100",
                                    "INSPO / drifting"}
    assert report.throughput[0].episodes == 1 and report.throughput[0].seconds > 0
    assert stages[0].startswith("recording") and len(stages) == stage_count(config) == 3 + (7 + 1 + 2) + 1
    flops = {t.label: t.gflop_per_call for t in report.latency}
    one_step = flops["Drifting (1 NFE)"]
    assert one_step > 0 and flops["Diffusion Policy (100 NFE)"] == pytest.approx(100 * one_step, rel=0.01)
    # The weights are frozen, so the backward pass is the noise's gradient alone: one more forward's FLOPs.
    assert report.inspo.f_flops > 0 and report.inspo.fb_flops == pytest.approx(2 * report.inspo.f_flops, rel=0.05)
    assert report.peak_gflops > 0 and all(report.peak_fraction(t) > 0 for t in report.latency)
    paths = benchmark.write_files(report, tmp_path / "out")
    assert {p.name for p in paths} == {"smoke_bench_latency.csv", "smoke_bench_np_scaling.csv",
                                       "smoke_bench_throughput.csv", "smoke_bench.md", "smoke_bench.json",
                                       "smoke_bench.png"}
    data = json.loads((tmp_path / "out" / "smoke_bench.json").read_text())
    assert data["inspo"]["np"] == 4 and len(data["np_scaling"]) == 2
    rows = list(csv.reader((tmp_path / "out" / "smoke_bench_latency.csv").open()))
    assert rows[0][0] == "Method" and len(rows) == 8
    assert (tmp_path / "out" / "smoke_bench.png").read_bytes()[:4] == b"\x89PNG"

