from __future__ import annotations

import io
from pathlib import Path

import pandas as pd
import pytest

from inspo_bench.report.tables import wilson

TOY = "doubles:toy_policy"


def test_wilson_interval_known_values() -> None:
    lo, hi = wilson(0, 50)
    assert lo == 0.0 and hi == pytest.approx(0.0713, abs=1e-3)
    lo, hi = wilson(25, 50)
    assert lo == pytest.approx(0.366, abs=1e-3) and hi == pytest.approx(0.634, abs=1e-3)


def test_table_formats_show_runs_and_nominal_in_parentheses(cli) -> None:
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2")[0] == 0
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2", "--nominal")[0] == 0
    code, md, _ = cli("table", "--suite", "pusht", "--format", "markdown")
    assert code == 0
    lines = md.strip().splitlines()
    assert lines[0].startswith("| Method | NFE | Param. | Score | CR% | Time [s] | Viol.")
    assert len(lines) == 3 and "Toy Policy" in lines[2] and "(" in lines[2].split("|")[4]
    code, latex, _ = cli("table", "--format", "latex")
    assert code == 0 and r"\toprule" in latex and r"$\pm$" in latex
    code, csv, _ = cli("table", "--format", "csv")
    assert code == 0 and csv.splitlines()[0].startswith("run_id,")
    code, rich_out, _ = cli("table")
    assert code == 0 and "Toy Policy" in rich_out


def test_nominal_parentheses_come_from_the_unsteered_run_only(cli) -> None:
    """A steerer's constraints-off run (a diagnostic) must not replace the unsteered policy's nominal score."""
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2", "--nominal")[0] == 0
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2")[0] == 0
    unsteered = pd.read_csv(io.StringIO(cli("table", "--format", "csv")[1])).iloc[0]["nominal"]
    assert cli("run", "--suite", "pusht", "--steerer", "best_of_n", "--n", "2", "--policy", TOY, "--scenes", "1",
               "--nominal")[0] == 0  # one scene: a different mean, so a mix-up would show
    after = pd.read_csv(io.StringIO(cli("table", "--format", "csv")[1]))
    assert after[after["steerer"] == "none"].iloc[0]["nominal"] == unsteered


def test_nominal_parentheses_come_from_the_same_checkpoint(cli, isolated) -> None:
    """A retrained policy's runs beside the old one's: its row must not show the old checkpoint's nominal."""
    import sqlite3

    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2", "--nominal")[0] == 0
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "2")[0] == 0
    with sqlite3.connect(isolated / "test.db") as db:  # as if the nominal run had used an older checkpoint
        db.execute("update runs set checkpoint_sha256 = 'older' where nominal")
    row = pd.read_csv(io.StringIO(cli("table", "--format", "csv")[1])).iloc[0]
    assert pd.isna(row["nominal"])


def test_runs_of_a_retrained_policy_show_their_checkpoint(cli, isolated) -> None:
    """Two runs of one configuration from different checkpoints read apart in Param., not as twin rows, and the
    policy's other rows say which checkpoint they ran."""
    import sqlite3

    run = ("run", "--suite", "pusht", "--policy", TOY, "--scenes", "1")
    assert cli(*run)[0] == 0
    with sqlite3.connect(isolated / "test.db") as db:  # as if that run had used an older checkpoint
        db.execute("update runs set checkpoint_sha256 = 'abcdef0123456789', config_hash = 'older', "
                   "config = json_set(config, '$.checkpoint_sha256', 'abcdef0123456789')")
    assert cli(*run)[0] == 0  # the current checkpoint's own run
    assert cli(*run, "--steerer", "best_of_n", "--n", "2")[0] == 0  # a steerer run on the current one only
    table = pd.read_csv(io.StringIO(cli("table", "--format", "csv")[1]))
    current = sorted(table["param"])[-1].removeprefix("ckpt ")
    assert sorted(table["param"]) == ["N=2, ckpt " + current, "ckpt abcdef012345", "ckpt " + current]


def test_a_task_whose_dynamics_changed_starts_new_runs_and_tables_only_those(cli, monkeypatch) -> None:
    """A task's task_version counts changes to how actions play out: a run of an older version is never
    resumed as today's, and the table shows today's runs only."""
    from dataclasses import replace

    from inspo_bench.core import registry

    run = ("run", "--suite", "pusht", "--policy", TOY, "--scenes", "1")
    assert cli(*run)[0] == 0
    shipped = registry.task_package
    monkeypatch.setattr(registry, "task_package", lambda name: replace(shipped(name), task_version=2))
    code, _, error = cli("table", "--suite", "pusht")
    assert code == 2 and "no finished episodes" in error  # the version-1 run is not today's
    code, out, _ = cli(*run)
    assert code == 0 and "1 episodes played, 0 already done" in out
    table = pd.read_csv(io.StringIO(cli("table", "--format", "csv")[1]))
    assert len(table) == 1


def test_runs_of_a_suite_whose_file_has_changed_since_are_left_out_of_its_table(cli, isolated) -> None:
    """A suite file edited since a run (another obstacle or step limit, say) makes that run another suite's:
    the table shows the runs of the file as it reads today."""
    import sqlite3

    run = ("run", "--suite", "pusht", "--policy", TOY, "--scenes", "1")
    assert cli(*run)[0] == 0
    with sqlite3.connect(isolated / "test.db") as db:  # as if pusht.toml had said max_steps = 1 then
        db.execute("update runs set config_hash = 'older', config = json_set(config, '$.suite.max_steps', 1)")
    code, _, error = cli("table", "--suite", "pusht")
    assert code == 2 and "no finished episodes" in error
    code, out, _ = cli(*run)
    assert code == 0 and "1 episodes played, 0 already done" in out
    assert len(pd.read_csv(io.StringIO(cli("table", "--format", "csv")[1]))) == 1


def test_a_database_with_only_nominal_runs_is_a_one_line_error(cli) -> None:
    assert cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "1", "--nominal")[0] == 0
    code, _, error = cli("table", "--suite", "pusht")
    assert code == 2 and "no finished episodes of a constrained run" in error and "Traceback" not in error


def test_runs_that_would_read_the_same_show_the_parameter_that_differs(cli) -> None:
    for limit in ("0", "1000"):
        args = ("run", "--suite", "smoke", "--steerer", "inspo", "--np", "4", "--kmax", "3", "--max-radius", limit)
        assert cli(*args)[0] == 0
    code, out, err = cli("table", "--format", "csv")
    assert code == 0, err
    assert sorted(pd.read_csv(io.StringIO(out))["param"]) == ["N_p=4, max_radius=0", "N_p=4, max_radius=1000"]


def test_pool_makes_one_row_of_a_configuration_over_its_generated_scene_sets(cli) -> None:
    tiny = ("--suite", str(Path(__file__).parent / "data" / "tiny.toml"), "--policy", "tiny_task:tiny_policy")
    for seed in ("5", "6"):
        assert cli("run", *tiny, "--steerer", "none", "--scene-seed", seed, "--scenes", "2")[0] == 0
    assert cli("run", *tiny, "--steerer", "none")[0] == 0  # the frozen scenes stay apart
    separate = pd.read_csv(io.StringIO(cli("table", "--format", "csv")[1]))
    assert sorted(separate["n"]) == [2, 2, 3]
    code, out, err = cli("table", "--format", "csv", "--pool")
    assert code == 0, err
    pooled = pd.read_csv(io.StringIO(out)).set_index("scene_set")["n"].to_dict()
    assert pooled == {"frozen": 3, "scene seeds 5, 6 pooled": 4}


def test_lift_runs_of_ten_trials_read_as_table_three_counts() -> None:
    from inspo_bench.report.tables import count_rows, counted

    rows = pd.DataFrame([{"method": "INSPO", "nfe": 1, "param": "N_p=32", "n": 10, "success": 8, "violated": 2,
                          "time_mean": 0.061, "time_std": 0.004}])
    assert counted("lift", rows) and not counted("pusht", rows)
    assert not counted("lift", rows.assign(n=50))  # lift50: the usual layout, with intervals
    header, body = count_rows(rows)
    assert header[3:] == ["# Success", "# Collision", "Time [s]"]
    assert body == [["INSPO", "1", "N_p=32", "8/10", "2/10", "0.061 ± 0.004"]]
