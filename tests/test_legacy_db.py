"""A database written before steerer configs and versions (tests/data/legacy_v1.db, made by the harness at
886155c on the smoke suite) keeps resuming, and `table` prints what it printed then (except that two rows
that would read the same now name the parameters that tell them apart)."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"
# The commands that made legacy_v1.db, in its flag spelling (--param was the only way to set feasible_on).
# INSPO's default fallback (verified), step guard (max_radius 1000) and evasive backup (on) have changed since,
# so its commands spell out the values those runs had; without them the same command now means a new run. Projection's
# runs of then are version 1 (an episode depended on the one before): today's projection is a new run.
OLD_INSPO = ("--fallback", "least-violating", "--max-radius", "0", "--evade", "off")
COMMANDS = [
    ("--steerer", "none", "--nominal"),
    ("--steerer", "none"),
    ("--steerer", "best_of_n"),
    ("--steerer", "inspo", "--np", "8", *OLD_INSPO),
    ("--steerer", "inspo", "--np", "8", *OLD_INSPO, "--param", "feasible_on=chunk", "--param", "max_step=0.5"),
    ("--steerer", "guided", "--nfe", "10", "--w", "30"),
]


@pytest.fixture
def legacy(isolated: Path) -> str:
    path = isolated / "legacy.db"
    shutil.copy(DATA / "legacy_v1.db", path)
    return f"sqlite:///{path}"


@pytest.mark.parametrize("args", COMMANDS, ids=[" ".join(a) for a in COMMANDS])
def test_old_runs_resume_without_replaying(cli, legacy: str, args: tuple[str, ...]) -> None:
    code, out, err = cli("run", "--suite", "smoke", *args, "--db", legacy)
    assert code == 0, err
    assert "0 episodes played, 2 already done" in out


def test_old_runs_are_adopted_under_their_new_identity(cli, legacy: str) -> None:
    path = legacy.removeprefix("sqlite:///")
    before = sqlite3.connect(path).execute("select count(*) from runs").fetchone()[0]
    code, _, err = cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "8", "--feasible-on", "chunk",
                       "--max-step", "0.5", *OLD_INSPO, "--db", legacy)
    assert code == 0, err
    rows = sqlite3.connect(path).execute("select count(*), sum(config like '%steerer_version%') from runs").fetchone()
    assert rows[0] == before  # no new run: the new flags name the old run
    assert rows[1] == 1  # only the adopted run was rewritten


def test_table_of_an_old_database_is_unchanged(cli, legacy: str) -> None:
    code, out, err = cli("table", "--suite", "smoke", "--format", "markdown", "--db", legacy)
    assert code == 0, err
    assert out == (DATA / "legacy_v1_table.md").read_text()


@pytest.mark.parametrize("args", [("--steerer", "inspo", "--np", "8"), ("--steerer", "projection")],
                         ids=["inspo", "projection"])
def test_todays_defaults_are_a_new_run_not_an_old_one(cli, legacy: str, args: tuple[str, ...]) -> None:
    code, out, err = cli("run", "--suite", "smoke", *args, "--db", legacy)
    assert code == 0, err
    assert "2 episodes played, 0 already done" in out
