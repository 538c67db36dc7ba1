"""Runs: rows per episode, resume without duplicates, determinism across executors, failures recorded."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from rows import assert_rows_equal
from sqlalchemy import create_engine, text

from inspo_bench.core import provenance
from inspo_bench.engine import runs

TOY = "doubles:toy_policy"


def _rows(path: Path, sql: str) -> list[tuple]:
    return create_engine(f"sqlite:///{path}").connect().execute(text(sql)).fetchall()


def test_run_writes_one_row_per_episode_and_resumes(cli, isolated: Path) -> None:
    code, out, _ = cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2")
    assert code == 0, out
    rows = _rows(isolated / "test.db", "select scene_index, status, score, task_score, violated, violation_steps, "
                                       "steps, control_steps, plan_s_mean from episodes order by scene_index")
    assert [r[0] for r in rows] == [0, 1] and all(r[1] == "done" for r in rows)
    for _, _, score, task_score, violated, viol_steps, steps, control, plan in rows:
        assert 0 <= task_score <= 100 and plan > 0 and control >= steps / 8
        assert score == (0.0 if violated else task_score) and violated == (viol_steps > 0)
    code, out, _ = cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "3")
    assert code == 0 and "1 episodes played, 2 already done" in out
    assert _rows(isolated / "test.db", "select count(*), count(distinct scene_index) from episodes") == [(3, 3)]
    runs = _rows(isolated / "test.db", "select steerer, policy, status, git_rev, versions, host from runs")
    assert len(runs) == 1 and runs[0][2] == "finished" and "torch" in runs[0][4]


def test_the_recorded_host_tells_apart_cpu_kinds_that_share_a_model_name() -> None:
    def cpuinfo(family: int, flags: str) -> str:
        block = f"processor\t: {{}}\nvendor_id\t: AuthenticAMD\ncpu family\t: {family}\nmodel\t\t: 49\n" \
                f"model name\t: AMD EPYC\nflags\t\t: fpu sse2 {flags}\n"
        return "\n".join(block.format(i) for i in range(2))
    older, newer = provenance.describe_cpu(cpuinfo(23, "avx2")), provenance.describe_cpu(cpuinfo(26, "avx2 avx512f"))
    assert older == "AMD EPYC [family 23 model 49, AVX2]" and newer == "AMD EPYC [family 26 model 49, AVX-512]"
    assert provenance.describe_cpu("processor\t: 0\nBogoMIPS\t: 50.00\n") is None  # no model name: falls back


def test_process_pool_gives_the_same_episodes_as_serial(cli, isolated: Path) -> None:
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2", "--db",
               f"sqlite:///{isolated / 'serial.db'}")[0] == 0
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2", "--workers", "2", "--db",
               f"sqlite:///{isolated / 'pool.db'}")[0] == 0
    query = "select scene_index, seed, task_score, violation_steps, steps from episodes order by scene_index"
    assert_rows_equal(_rows(isolated / "serial.db", query), _rows(isolated / "pool.db", query))


def test_shipped_policy_gives_identical_episodes_serial_and_pooled(cli, isolated: Path) -> None:
    for name, workers in (("serial", "1"), ("pool", "2")):
        assert cli("run", "--suite", "smoke", "--policy", "drifting", "--workers", workers, "--db",
                   f"sqlite:///{isolated / (name + '.db')}")[0] == 0
    query = "select scene_index, task_score, violation_steps, steps from episodes order by scene_index"
    assert_rows_equal(_rows(isolated / "serial.db", query), _rows(isolated / "pool.db", query))


def test_interrupted_run_resumes_with_no_duplicate_and_no_missing_episode(cli, isolated: Path,
                                                                          interrupt_after_first_write) -> None:
    code, _, err = cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "3")
    assert code == 3 and "resume" in err
    assert _rows(isolated / "test.db", "select status from runs") == [("interrupted",)]
    assert _rows(isolated / "test.db", "select count(*) from episodes") == [(1,)]
    code, out, _ = cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "3")
    assert code == 0 and "2 episodes played, 1 already done" in out
    assert _rows(isolated / "test.db", "select scene_index from episodes order by scene_index") == [(0,), (1,), (2,)]


def test_an_exception_in_an_episode_is_a_failed_row_and_the_run_goes_on(cli, isolated: Path) -> None:
    code, out, _ = cli("run", "--suite", "pusht", "--policy", "doubles:failing_policy", "--scenes", "4")
    assert code == 3, "an episode failed: exit code 3"
    rows = _rows(isolated / "test.db", "select status, error from episodes")
    statuses = [r[0] for r in rows]
    assert "failed" in statuses and len(rows) == 4
    assert all("toy policy refuses" in r[1] for r in rows if r[0] == "failed")
    assert "failed" in out
    code, shown, _ = cli("show", "1")
    assert code == 0 and "RuntimeError" in shown


def test_nominal_run_is_a_separate_run_with_constraints_off(cli, isolated: Path) -> None:
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2")[0] == 0
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2", "--nominal")[0] == 0
    rows = _rows(isolated / "test.db", "select r.nominal, e.violation_steps, e.score, e.task_score "
                                       "from episodes e join runs r on r.id = e.run_id")
    assert len(rows) == 4
    assert all(v == 0 and s == ts for nominal, v, s, ts in rows if nominal)


def test_locked_database_is_one_line_and_exit_2(cli, isolated: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = isolated / "locked.db"
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "1", "--db", f"sqlite:///{path}")[0] == 0
    monkeypatch.setattr(runs.db, "SQLITE_TIMEOUT_S", 0.2)
    holder = sqlite3.connect(path)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        code, _, err = cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2", "--db", f"sqlite:///{path}")
    finally:
        holder.rollback()
        holder.close()
    assert code == 2 and "locked" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_progress_in_a_log_file_is_plain_lines(cli, isolated: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    code, _, err = cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2")
    assert code == 0 and "scene 0 (1/2) done" in err and "scene 1 (2/2) done" in err
