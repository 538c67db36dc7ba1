"""The Ray executor on a local Ray instance: same rows as a local run, and a lost worker is retried."""

from __future__ import annotations

import os
import sqlite3
from collections.abc import Iterator
from pathlib import Path

import pytest
from rows import assert_rows_equal

REQUIRED = os.environ.get("INSPO_REQUIRE_RAY") == "1"
TESTS = Path(__file__).parent


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """One local Ray instance for the module; its workers can import the test doubles."""
    if REQUIRED:
        import ray
    else:
        ray = pytest.importorskip("ray")
    marker = tmp_path_factory.mktemp("ray") / "crashed"
    saved = {k: os.environ.get(k) for k in ("PYTHONPATH", "INSPO_TEST_CRASH_MARKER")}
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTS), saved["PYTHONPATH"]]))
    os.environ["INSPO_TEST_CRASH_MARKER"] = str(marker)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield marker
    finally:
        ray.shutdown()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _rows(db: Path) -> list[tuple]:
    with sqlite3.connect(db) as conn:
        return conn.execute("SELECT scene_index, status, score, steps, violation_steps, control_steps FROM episodes "
                            "ORDER BY scene_index").fetchall()


def test_ray_run_writes_the_same_rows_as_a_local_run(cli, local_ray: Path, isolated: Path) -> None:
    for name, extra in (("local", []), ("ray", ["--executor", "ray", "--workers", "2"])):
        code, _, err = cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "4", "--db",
                             f"sqlite:///{isolated / name}.db", *extra)
        assert code == 0, err
    ray_rows = _rows(isolated / "ray.db")
    assert [r[0] for r in ray_rows] == [0, 1] and all(r[1] == "done" for r in ray_rows)
    assert_rows_equal(ray_rows, _rows(isolated / "local.db"))


def test_a_lost_ray_worker_is_restarted_and_its_episode_retried(cli, local_ray: Path, isolated: Path) -> None:
    code, _, err = cli("run", "--suite", "smoke", "--policy", "doubles:crash_once_policy", "--executor", "ray",
                       "--workers", "2", "--db", f"sqlite:///{isolated / 'crash.db'}")
    assert code == 0, err
    assert local_ray.exists(), "the double should have killed one actor process"
    assert [(r[0], r[1]) for r in _rows(isolated / "crash.db")] == [(0, "done"), (1, "done")]


def test_more_workers_than_cluster_cpus_is_a_clean_error(cli, local_ray: Path) -> None:
    code, _, err = cli("run", "--suite", "smoke", "--policy", "doubles:toy_policy", "--executor", "ray",
                       "--workers", "5")
    assert code == 2 and "the Ray cluster has 2 CPUs" in err
