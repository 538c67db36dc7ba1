"""The latency benchmark: replay is deterministic, the limit arithmetic is right, every output is written."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from inspo_bench.bench import (
    BenchConfig,
    Timing,
    limit_ms,
    percentile,
    record,
    replay,
    run_benchmark,
    stage_count,
)
from inspo_bench.report import benchmark
from inspo_bench.spec import load_suite
from inspo_bench.worker import Recipe, Worker


def test_percentile_interpolates() -> None:
    assert percentile([1.0, 2.0, 3.0, 4.0, 5.0], 50) == 3.0
    assert percentile([0.0, 10.0], 90) == pytest.approx(9.0)
    assert percentile([7.0], 90) == 7.0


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
    assert stages[0].startswith("recording") and len(stages) == stage_count(config) == 1 + (7 + 1 + 2) + 1
    paths = benchmark.write_files(report, tmp_path / "out")
    assert {p.name for p in paths} == {"smoke_bench_latency.csv", "smoke_bench_np_scaling.csv",
                                       "smoke_bench_throughput.csv", "smoke_bench.md", "smoke_bench.json",
                                       "smoke_bench.png"}
    data = json.loads((tmp_path / "out" / "smoke_bench.json").read_text())
    assert data["inspo"]["np"] == 4 and len(data["np_scaling"]) == 2
    rows = list(csv.reader((tmp_path / "out" / "smoke_bench_latency.csv").open()))
    assert rows[0][0] == "Method" and len(rows) == 8
    assert (tmp_path / "out" / "smoke_bench.png").read_bytes()[:4] == b"\x89PNG"

