"""The command line's contract (issue 55): bad input is one line, exit 2, no traceback and no change to the
database; sweeps are checked before the first episode; exit 3 for failed or unfinished runs; logs without a
terminal; `runs`; leases; plans."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from inspo_bench.engine.plans import RunSpec, read_plan
from inspo_bench.store import db

TOY = "doubles:toy_policy"
PLANS = Path(__file__).parent.parent / "plans"


def _dump(path: Path) -> list[str]:
    with sqlite3.connect(path) as conn:
        return list(conn.iterdump())


@pytest.fixture(scope="module")
def populated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A database holding one finished smoke run (run 1), made once for the bad-input table."""
    from inspo_bench.cli import main

    folder = tmp_path_factory.mktemp("populated")
    path = folder / "template.db"
    old = {k: os.environ.get(k) for k in ("INSPO_SCENE_CACHE",)}
    os.environ["INSPO_SCENE_CACHE"] = str(folder / "scenes")
    try:
        assert main(["run", "--suite", "smoke", "--policy", TOY, "--db", f"sqlite:///{path}"]) == 0
    finally:
        for k, v in old.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    return path


def _bad_plan(folder: Path) -> str:
    (folder / "bad.toml").write_text("[[run]]\nsuite = 'smoke'\nnp = [8, 'many'\n")
    return str(folder / "bad.toml")


BAD_INPUTS = [
    (("run", "--suite", "nope"), "unknown suite 'nope'"),
    (("run", "--suite", "[/x]"), "unknown suite '[/x]'"),
    (("run", "--suite", "a" * 5000), "unknown suite 'aaaa"),
    (("run", "--suite", "exp[v2]/s.toml"), "unknown suite 'exp[v2]/s.toml'"),
    (("run", "--suite", "smoke", "--steerer", "magic"), "unknown steerer 'magic'"),
    (("run", "--suite", "smoke", "--policy", "no_such_policy"), "unknown policy 'no_such_policy'"),
    (("run", "--suite", "smoke", "--policy", "os:getcwd"), "is not a policy factory"),
    (("run", "--suite", "smoke", "--policy", "nomodule.x:y"), "cannot import policy"),
    (("run", "--suite", "smoke", "--policy", TOY, "--n-scenes", "0"), "--n-scenes must be a positive integer"),
    (("run", "--suite", "smoke", "--policy", TOY, "--scenes", "-3"), "--n-scenes must be a positive integer"),
    (("run", "--suite", "smoke", "--policy", TOY, "--workers", "0"), "--workers must be at least 1"),
    (("run", "--suite", "smoke", "--policy", TOY, "--scene-seed", "99999999999999999999"), "--scene-seed must be"),
    (("run", "--suite", "smoke", "--policy", TOY, "--scene-seed", "-1"), "--scene-seed must be"),
    (("run", "--suite", "smoke", "--steerer", "inspo", "--np", "8,abc"), "--np must be an integer"),
    (("run", "--suite", "smoke", "--steerer", "inspo", "--np", "100000000"), "the population alone needs"),
    (("run", "--suite", "smoke", "--steerer", "inspo", "--np", "1"), "--np must be an integer >= 2"),
    (("run", "--suite", "smoke", "--steerer", "best_of_n", "--n", "0"), "--n must be"),
    (("run", "--suite", "smoke", "--steerer", "none", "--lambda-c", "3"), "has no parameter 'lambda_c'"),
    (("run", "--suite", "smoke", "--steerer", "cem", "--elites", "40"), "--elites (40) must not exceed --np (32)"),
    (("run", "--suite", "smoke", "--nfe", "10"), "takes no --nfe"),
    (("run", "--suite", "smoke", "--nfe", "ten"), "--nfe wants numbers"),
    (("run", "--suite", "smoke", "--policy", TOY, "--executor", "dask"), "--executor must be one of local, ray"),
    (("run", "--suite", "smoke", "--policy", TOY, "--db", ""), "--db is empty"),
    (("run", "--suite", "smoke", "--policy", TOY, "--db", "not a url"), "not a database URL"),
    (("run", "--suite", "smoke", "--policy", TOY, "--param", "oops"), "--param wants KEY=VALUE"),
    (("run", "--suite", "smoke", "--nominal", "true"), "unexpected extra argument"),
    (("run",), "run needs --suite"),
    (("run", "--plan", "missing.toml"), "cannot read plan missing.toml"),
    (("run", "--plan", "BAD_PLAN"), "is not valid TOML"),
    (("run", "--plan", str(PLANS / "nominal-pusht.toml"), "--suite", "smoke"), "--plan names every run itself"),
    (("table", "--db", "sqlite:///missing.db"), "no database at missing.db"),
    (("table", "--format", "pdf"), "--format must be one of"),
    (("table", "--columns", "magic"), "--columns must be among"),
    (("show", "999"), "no run 999"),
    (("show", "x"), "Invalid value for 'run_id'"),
    (("compare", "1", "999"), "999"),
    (("runs", "--format", "xml"), "--format must be one of rich, json, csv"),
    (("runs", "--db", "sqlite:///missing.db"), "no database at missing.db"),
    (("plots", "--db", "sqlite:///missing.db"), "no database at missing.db"),
    (("report", "--out", "page.html", "--no-videos"), "without --inline the report is a folder"),
    (("report", "--out", "/proc/inspo-report", "--no-videos"), "cannot write to /proc/inspo-report"),
    (("video", "999"), "999"),
    (("scenes", "smoke", "--format", "yaml"), "--format must be table or json"),
    (("scenes", "smoke", "--seed", "99999999999"), "--seed must be an integer from 0"),
    (("scenes", "smoke", "--n-scenes", "0"), "--n-scenes and --workers must be at least 1"),
    (("nonsense",), "No such command 'nonsense'"),
]


@pytest.mark.parametrize("args, message", BAD_INPUTS, ids=[" ".join(a)[:60] for a, _ in BAD_INPUTS])
def test_bad_input_is_one_line_exit_2_and_leaves_the_database_as_it_was(cli, isolated: Path, populated: Path,
                                                                         args: tuple[str, ...], message: str) -> None:
    database = isolated / "test.db"
    database.write_bytes(populated.read_bytes())
    before = _dump(database)
    args = tuple(_bad_plan(isolated) if a == "BAD_PLAN" else a for a in args)
    code, _, err = cli(*args)
    assert code == 2, err
    assert message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert _dump(database) == before, "a refused command must not change the database"


def test_rich_markup_and_emoji_codes_in_data_are_printed_as_they_are(cli) -> None:
    code, _, err = cli("run", "--suite", "seed:thumbs_down:[bold]x[/bold]")
    assert code == 2 and "'seed:thumbs_down:[bold]x[/bold]'" in err


def test_an_unexpected_error_is_one_line_naming_the_command_and_debug_shows_the_traceback(cli, monkeypatch) -> None:
    def broken() -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr("inspo_bench.core.spec.list_suites", broken)
    code, _, err = cli("suites")
    assert code == 2 and "unexpected RuntimeError in `inspo-bench suites`: boom" in err and "--debug" in err
    assert len(err.strip().splitlines()) == 1
    code, _, err = cli("--debug", "suites")
    assert code == 2 and "Traceback" in err and "boom" in err


def test_a_sweep_with_one_bad_value_plays_nothing(cli, isolated: Path) -> None:
    code, _, err = cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "8,abc")
    assert code == 2 and "--np" in err
    assert _count(isolated / "test.db", "runs") == 0 and _count(isolated / "test.db", "episodes") == 0


def _count(path: Path, table: str) -> int:
    if not path.exists():
        return 0
    with sqlite3.connect(path) as conn:
        return conn.execute(f"select count(*) from {table}").fetchone()[0]


def test_a_run_whose_steerer_raises_exits_3_and_runs_lists_it_incomplete(cli) -> None:
    code, out, _ = cli("run", "--suite", "smoke", "--steerer", "doubles:FailingSteerer", "--policy", TOY)
    assert code == 3 and "failed" in out
    code, out, _ = cli("runs", "--format", "json")
    listed = json.loads(out)
    assert code == 0 and len(listed) == 1
    assert listed[0]["status"] == "incomplete" and listed[0]["finished"] == 0 and listed[0]["planned"] == 2
    code, out, _ = cli("runs", "--format", "csv", "--status", "incomplete")
    assert code == 0 and out.splitlines()[0].startswith("id,suite,steerer,params") and len(out.splitlines()) == 2
    code, out, _ = cli("run", "--suite", "smoke", "--policy", "doubles:failing_policy")
    assert code == 3, "a policy that raises on some scenes: failed episodes, exit 3"


def test_without_a_terminal_each_finished_episode_is_a_line_in_the_log_as_it_happens(isolated: Path) -> None:
    tests = str(Path(__file__).parent)
    log = isolated / "run.log"
    env = {**os.environ, "PYTHONPATH": tests}
    with log.open("w") as stderr:
        proc = subprocess.Popen([sys.executable, "-c", "from inspo_bench.cli import entry; entry()", "run",
                                 "--suite", "smoke", "--policy", "doubles:slow_policy"], env=env,
                                stdout=subprocess.DEVNULL, stderr=stderr)
        try:
            lines: list[str] = []
            for _ in range(600):  # the first of two slow episodes is logged long before the run ends
                lines = [line for line in log.read_text().splitlines() if "scene" in line and "score" in line]
                if lines or proc.poll() is not None:
                    break
                time.sleep(0.1)
            assert lines and proc.poll() is None, "a line per episode while the run still plays"
            assert "run 1: scene " in lines[0] and "(1/2)" in lines[0] and "violated" in lines[0]
        finally:
            proc.kill()
            proc.wait()


def test_a_second_driver_on_a_running_run_stops_at_once_naming_the_holder(cli, isolated: Path) -> None:
    code, _, _ = cli("run", "--suite", "smoke", "--policy", TOY, "--n-scenes", "1")
    assert code == 0
    engine = db.open_db(f"sqlite:///{isolated / 'test.db'}")
    db.claim_run(engine, 1, 2, "elsewhere 12345")  # another host's live driver holds run 1's lease
    code, _, err = cli("run", "--suite", "smoke", "--policy", TOY, "--n-scenes", "1")
    assert code == 2 and "run 1 is being played by another driver (elsewhere 12345" in err
    dead = f"{db.holder_id().rpartition(' ')[0]} 999999999"  # a process of this host that no longer exists
    with engine.begin() as conn:
        conn.exec_driver_sql(f"update run_drivers set holder = '{dead}'")
        conn.exec_driver_sql("update runs set status = 'running'")
    code, out, _ = cli("runs", "--format", "json")
    assert json.loads(out)[0]["status"] == "stale"
    code, out, _ = cli("run", "--suite", "smoke", "--policy", TOY, "--n-scenes", "1")
    assert code == 0 and "0 episodes played" in out, "a dead driver's lease is taken over"


def test_a_table_row_below_its_planned_count_is_marked(cli, interrupt_after_first_write) -> None:
    assert cli("run", "--suite", "smoke", "--policy", TOY)[0] == 3
    code, out, _ = cli("table", "--format", "markdown")
    assert code == 0 and "| 1 of 2 |" in out


def test_help_has_short_flag_version_and_negatable_booleans(cli) -> None:
    code, out, _ = cli("--version")
    assert code == 0 and out.startswith("inspo-bench ")
    code, out, _ = cli("run", "-h")
    assert code == 0 and "--no-nominal" in out and "--n-scenes" in out and "<bool>" not in out
    assert "Steerer inspo" in out and "Default: inspo 32" in out
    code, out, _ = cli("steerers")
    assert code == 0 and "inspo" in out and "--np 32" in out
    code, out, _ = cli("policies")
    assert code == 0 and "flow" in out and "diffusion" in out


def test_inspo_home_moves_the_default_database(cli, isolated: Path, monkeypatch) -> None:
    monkeypatch.delenv("INSPO_DB")
    monkeypatch.setenv("INSPO_HOME", str(isolated / "elsewhere"))
    assert cli("run", "--suite", "smoke", "--policy", TOY, "--n-scenes", "1")[0] == 0
    assert (isolated / "elsewhere" / "inspo.db").is_file() and not (isolated / "results").exists()


def test_a_plan_runs_its_grid_in_order_and_resumes(cli, isolated: Path) -> None:
    plan = isolated / "p.toml"
    plan.write_text('suite = "smoke"\n[[run]]\nsteerer = "none"\npolicy = "doubles:toy_policy"\n'
                    'nominal = [true, false]\n[[run]]\nsteerer = "best_of_n"\npolicy = "doubles:toy_policy"\n'
                    'n = [2, 3]\n')
    code, out, _ = cli("run", "--plan", str(plan), "--dry-run")
    assert code == 0 and "4 runs checked (dry run" in out and out.count("new") == 4
    assert not (isolated / "test.db").exists(), "a dry run writes nothing"
    code, out, _ = cli("run", "--plan", str(plan))
    assert code == 0 and "4 runs: 4 complete" in out
    code, out, _ = cli("run", "--plan", str(plan))
    assert code == 0 and out.count("0 episodes played") == 4, "resuming a finished plan plays nothing"
    code, out, _ = cli("run", "--plan", str(plan), "--dry-run")
    assert code == 0 and "new" not in out and out.count("2/2") == 4


def test_the_paper_plans_name_the_runs_the_make_targets_ran() -> None:
    specs = read_plan(PLANS / "paper-pusht.toml")
    expected = [RunSpec("pusht", "none", {}, p, nominal=n) for p in ("drifting", "diffusion") for n in (True, False)]
    expected += [RunSpec("pusht", "best_of_n")]
    expected += [RunSpec("pusht", "projection", {"target": t}) for t in ("rollout", "waypoints")]
    expected += [RunSpec("pusht", "inspo", {"np": n}) for n in (8, 16, 32)]
    expected += [RunSpec("pusht", "guided", {"w": w}, nfe=f) for f in (10, 100) for w in (3, 30, 300)]
    assert specs == expected
    can = read_plan(PLANS / "heldout-can.toml")
    assert {s.scene_seed for s in can} == {101, 102, 103} and all(s.n_scenes == 20 for s in can)
    assert next(s for s in can if s.steerer == "guided").params == {"w": 100}
    for plan in PLANS.glob("*.toml"):
        assert read_plan(plan), plan


def test_stored_text_with_brackets_and_colons_is_shown_as_stored(cli, isolated: Path) -> None:
    assert cli("run", "--suite", "smoke", "--policy", TOY, "--n-scenes", "1")[0] == 0
    with sqlite3.connect(isolated / "test.db") as conn:
        conn.execute("update runs set host = 'AMD EPYC [family 25 model 1, AVX2] seed:thumbs_down:g1'")
    code, out, _ = cli("show", "1")
    assert code == 0 and "AMD EPYC [family 25 model 1, AVX2] seed:thumbs_down:g1" in out


def test_score_intervals_in_plots_stay_within_the_score_range() -> None:
    import pandas as pd

    from inspo_bench.report.plots import score_bars

    rows = pd.DataFrame({"score": [2.0, 98.0, 50.0], "score_sd": [20.0, 20.0, 1.0], "n": [10, 10, 10]})
    low, high = score_bars(rows)
    assert low[0] == 2.0 and high[1] == 2.0, "cut at 0 and at 100"
    assert low[2] == high[2] > 0


def test_show_gives_a_steerers_mean_iterations_to_match_budgets_with(cli) -> None:
    assert cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "4", "--kmax", "3")[0] == 0
    code, out, _ = cli("show", "1")
    assert code == 0 and "iterations per control step: " in out
    mean = float(out.split("iterations per control step: ")[1].split()[0])
    assert 2.0 <= mean <= 3.0, "between INSPO's kmin (2) and this run's kmax (3)"
