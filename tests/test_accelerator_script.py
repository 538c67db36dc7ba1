"""benchmarks/accelerator.sh, the one script an accelerator machine runs, end to end on the CPU on `smoke`:
it must not first fail on the GPU machine, whose minutes are few."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_accelerator_script_runs_end_to_end_on_the_cpu(tmp_path: Path) -> None:
    knobs = {"DEVICE": "cpu", "SUITES": "smoke", "FAST": "0", "NP_SWEEP": "2,4", "METHODS": "drifting",
             "BENCH_SCENES": "1", "BENCH_STEPS": "2", "BENCH_REPS": "1", "PUSHT_SCENES": "1", "CAN_SCENES": "0",
             "BENCH": str(Path(sys.executable).parent / "inspo-bench")}
    out = tmp_path / "acc"
    done = subprocess.run(["bash", str(ROOT / "benchmarks" / "accelerator.sh"), str(out)], cwd=tmp_path,
                          env={**os.environ, **knobs}, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "device cpu" in (out / "device.txt").read_text()
    assert (out / "bench_smoke" / "smoke_bench_latency.csv").exists()
    with sqlite3.connect(out / "runs.db") as db:
        assert db.execute("SELECT count(*) FROM episodes WHERE status = 'done'").fetchone()[0] == 1
    assert "INSPO" in (out / "runs_table.md").read_text()
    assert (out / "stages.txt").read_text().splitlines()[-1].endswith("done")
