"""Faults: NaN/Inf chunks are never executed, and a run killed with SIGKILL resumes exactly."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from doubles import NanPolicy
from rows import assert_rows_equal
from test_steerers import SCENE, _context

from inspo_bench.core.spec import load_suite
from inspo_bench.engine.episode import play_episode
from inspo_bench.steer.best_of_n import BestOfNSteerer
from inspo_bench.steer.cost import NonFiniteActions
from inspo_bench.steer.inspo import FALLBACKS, InspoSteerer
from inspo_bench.steer.none import NoSteerer
from inspo_bench.tasks.pusht.task import PushTTask


@pytest.mark.parametrize("fallback", FALLBACKS)
def test_inspo_never_picks_a_nan_particle(fallback: str) -> None:
    ctx, _ = _context()
    ctx.policy = NanPolicy()
    for kmax in (1, 30):  # fallback after one iteration, and a full optimization
        plan = InspoSteerer(np=8, kmin=1, kmax=kmax, fallback=fallback).plan(ctx)
        assert np.all(np.isfinite(plan.actions))


def test_best_of_n_never_picks_a_nan_sample() -> None:
    ctx, _ = _context()
    ctx.policy = NanPolicy()
    assert np.all(np.isfinite(BestOfNSteerer(n=16).plan(ctx).actions))


@pytest.mark.parametrize("steerer", [InspoSteerer(np=4, kmax=3), BestOfNSteerer(n=4)])
def test_all_nan_chunks_raise_instead_of_executing(steerer) -> None:
    ctx, _ = _context()
    ctx.policy = NanPolicy(everywhere=True)
    with pytest.raises(NonFiniteActions):
        steerer.plan(ctx)


def test_runner_refuses_a_non_finite_plan() -> None:
    suite = load_suite("smoke")
    result = play_episode(PushTTask("state", 16), NanPolicy(everywhere=True), NoSteerer(), SCENE, suite)
    assert result.status == "failed" and "non-finite" in (result.error or "")
    assert result.steps == 0  # nothing reached the simulator


def _rows(db: Path) -> list[tuple]:
    with sqlite3.connect(db) as conn:
        return conn.execute("SELECT scene_index, status, score, task_score, steps, violation_steps, control_steps "
                            "FROM episodes ORDER BY scene_index").fetchall()


def _count(db: Path) -> int:
    try:
        with sqlite3.connect(db, timeout=1) as conn:
            return conn.execute("SELECT COUNT(*) FROM episodes").fetchone()[0]
    except sqlite3.OperationalError:  # not created yet, or locked this instant
        return 0


def _command(db: Path, workers: int) -> list[str]:
    return [sys.executable, "-c", "from inspo_bench.cli import entry; entry()", "run", "--suite", "pusht",
            "--steerer", "none", "--policy", "drifting", "--scenes", "5", "--workers", str(workers),
            "--db", f"sqlite:///{db}"]


@pytest.mark.parametrize("workers", [1, 2])
def test_sigkill_then_rerun_gives_each_planned_episode_once(tmp_path: Path, workers: int) -> None:
    env = {**os.environ, "INSPO_SCENE_CACHE": str(tmp_path / "scenes")}
    clean_db, killed_db = tmp_path / "clean.db", tmp_path / "killed.db"
    subprocess.run(_command(clean_db, 1), check=True, env=env, capture_output=True)
    proc = subprocess.Popen(_command(killed_db, workers), env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while _count(killed_db) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, mid-run
    proc.wait()
    before = _rows(killed_db)
    assert 2 <= len(before) < 5, "the kill should land mid-run"
    subprocess.run(_command(killed_db, workers), check=True, env=env, capture_output=True)
    after = _rows(killed_db)
    assert [r[0] for r in after] == [0, 1, 2, 3, 4]  # every planned episode, each exactly once
    assert set(before) <= set(after)  # episodes finished before the kill were kept, not replayed
    assert_rows_equal(after, _rows(clean_db))  # and everything equals an uninterrupted run
    with sqlite3.connect(killed_db) as conn:
        assert conn.execute("SELECT status FROM runs").fetchall() == [("finished",)]


def test_nan_gradient_step_moves_nothing() -> None:
    x = torch.zeros(2, 3, requires_grad=True)
    total = (x * torch.tensor([1.0, float("nan"), 2.0])).sum(-1)
    stepped, held = InspoSteerer(np=2).descend(x, total)
    assert torch.isfinite(stepped).all() and stepped[0, 1] == 0 and held == 0


def test_a_nan_policy_run_records_failed_rows_that_show_reports(cli) -> None:
    code, out, _ = cli("run", "--suite", "smoke", "--policy", "doubles:nan_everywhere_policy")
    assert code == 3 and "2 failed" in out
    code, shown, _ = cli("show", "1")
    assert code == 0 and "NonFiniteActions" in shown


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found |= {int(c) for c in (task / "children").read_text().split()}
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_sigterm_stops_the_driver_and_its_workers_and_saves_the_status(tmp_path: Path) -> None:
    tests = str(Path(__file__).parent)
    env = {**os.environ, "INSPO_SCENE_CACHE": str(tmp_path / "scenes"), "PYTHONPATH": tests}
    db = tmp_path / "termed.db"
    command = [sys.executable, "-c", "from inspo_bench.cli import entry; entry()", "run", "--suite", "smoke",
               "--policy", "doubles:slow_policy", "--workers", "2", "--db", f"sqlite:///{db}"]
    proc = subprocess.Popen(command, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while len(_children(proc.pid)) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        time.sleep(8)  # the workers start up and are inside their first episodes (25 s each)
        workers = _children(proc.pid)
        assert len(workers) >= 2, "the run should have started its worker processes"
        proc.send_signal(signal.SIGTERM)  # the driver alone, as `kill PID` or a scheduler sends it
        assert proc.wait(timeout=10) == 3, "the driver stops without waiting for the episodes in flight"
        deadline = time.monotonic() + 10
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(pid) for pid in workers), "no worker may outlive its driver"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    with sqlite3.connect(db) as conn:
        assert conn.execute("SELECT status FROM runs").fetchall() == [("interrupted",)]
        assert conn.execute("SELECT COUNT(*) FROM episodes").fetchone()[0] == 0
