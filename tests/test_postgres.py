"""A real PostgreSQL server: runs, tables, concurrent drivers, and passwords kept out of messages."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from postgres_server import fresh_database, postgres_server
from sqlalchemy import create_engine, text

REQUIRED = os.environ.get("INSPO_REQUIRE_POSTGRES") == "1"
TOY = "doubles:toy_policy"


@pytest.fixture(scope="module")
def pg_admin() -> Iterator[str]:
    if not REQUIRED:
        pytest.importorskip("psycopg")
    with postgres_server() as url:
        if url is None:
            if REQUIRED:
                pytest.fail("INSPO_REQUIRE_POSTGRES=1 but no PostgreSQL server binaries (initdb, pg_ctl) were found")
            pytest.skip("no PostgreSQL server binaries (initdb, pg_ctl)")
        yield url


def _query(url: str, sql: str) -> list[tuple]:
    engine = create_engine(url)
    try:
        with engine.connect() as conn:
            return [tuple(row) for row in conn.execute(text(sql))]
    finally:
        engine.dispose()


def _driver(url: str, steerer: str, tmp_path: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent), "INSPO_SCENE_CACHE": str(tmp_path / "scenes")}
    cmd = [sys.executable, "-c", "from inspo_bench.cli import entry; entry()", "run", "--suite", "pusht",
           "--scenes", "4", "--policy", TOY, "--steerer", steerer, "--db", url]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _finish(*procs: subprocess.Popen[bytes]) -> None:
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err.decode()[-2000:]


def test_a_run_and_its_table_on_postgres(cli, pg_admin: str) -> None:
    url = fresh_database(pg_admin)
    code, _, err = cli("run", "--suite", "smoke", "--policy", TOY, "--db", url)
    assert code == 0, err
    assert _query(url, "SELECT COUNT(*), COUNT(DISTINCT scene_index) FROM episodes") == [(2, 2)]
    code, table, _ = cli("table", "--db", url, "--format", "markdown")
    assert code == 0 and "Toy Policy" in table
    code, again, _ = cli("run", "--suite", "smoke", "--policy", TOY, "--db", url)  # resumes: nothing left
    assert code == 0 and "0 episodes played, 2 already done" in again


def test_two_drivers_write_different_runs_at_once(pg_admin: str, tmp_path: Path) -> None:
    url = fresh_database(pg_admin)
    _finish(_driver(url, "none", tmp_path), _driver(url, "best_of_n", tmp_path))
    runs = _query(url, "SELECT r.steerer, r.status, COUNT(e.id), COUNT(DISTINCT e.scene_index) FROM runs r "
                       "JOIN episodes e ON e.run_id = r.id GROUP BY r.id, r.steerer, r.status ORDER BY r.steerer")
    assert runs == [("best_of_n", "finished", 4, 4), ("none", "finished", 4, 4)]


def test_two_drivers_racing_on_one_run_never_duplicate_an_episode(pg_admin: str, tmp_path: Path) -> None:
    url = fresh_database(pg_admin)
    codes = []
    for proc in [_driver(url, "none", tmp_path) for _ in range(2)]:
        _, err = proc.communicate(timeout=300)
        codes.append(proc.returncode)
        # the second driver either finds the run done or stops at once naming the lease's holder
        assert proc.returncode == 0 or (proc.returncode == 2 and b"being played by another driver" in err), err
    assert 0 in codes
    assert _query(url, "SELECT COUNT(*) FROM runs") == [(1,)]
    rows = _query(url, "SELECT scene_index, status FROM episodes ORDER BY scene_index")
    assert rows == [(i, "done") for i in range(4)]


def test_passwords_in_urls_are_never_printed(cli, pg_admin: str) -> None:
    code, _, err = cli("run", "--suite", "smoke", "--policy", TOY,
                       "--db", "postgresql+psycopg://alice:s3cret-pw@127.0.0.1:1/nowhere")
    assert code == 2 and "s3cret-pw" not in err and "***" in err
    assert len(err.strip().splitlines()) == 1
