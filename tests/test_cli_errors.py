"""Bad input gets one clear line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

TOY = "doubles:toy_policy"


@pytest.mark.parametrize("args, message", [
    (("run", "--suite", "nope"), "unknown suite 'nope'"),
    (("run", "--suite", "pusht", "--steerer", "magic", "--policy", TOY), "unknown steerer 'magic'"),
    (("run", "--suite", "pusht", "--policy", "no_such_policy"), "unknown policy 'no_such_policy'"),
    (("run", "--suite", "pusht", "--policy", "nomodule.x:y"), "cannot import policy"),
    (("run", "--suite", "pusht", "--policy", TOY, "--scenes", "0"), "--n-scenes must be a positive integer"),
    (("run", "--suite", "pusht", "--policy", TOY, "--scenes", "51"), "50 frozen scenes, 51 requested"),
    (("run", "--suite", "pusht", "--policy", TOY, "--workers", "0"), "--workers must be at least 1"),
    (("run", "--suite", "pusht", "--policy", TOY, "--scenes", "two"), "Invalid value for '--n-scenes' / '--scenes'"),
    (("run", "--suite", "pusht", "--policy", TOY, "--param", "oops"), "--param wants KEY=VALUE"),
    (("run", "--suite", "pusht", "--policy", TOY, "--scene-seed", "x"), "Invalid value for '--scene-seed'"),
    (("render-demos", "--suite", "pusht"), "observes state vectors"),
    (("render-demos", "--suite", "pusht_image", "--dataset", "missing.npz"), "does not exist"),
    (("scenes", "pusht", "--seed", "1", "--n", "0"), "--n-scenes and --workers must be at least 1"),
    (("scenes", "pusht", "--format", "yaml"), "--format must be table or json"),
    (("table", "--format", "pdf"), "--format must be one of"),
    (("table",), "no database at"),
    (("show", "7"), "no database at"),
    (("demos", "nowhere", "--episodes", "1"), "unknown task 'nowhere'"),
    (("demos", "pusht", "--episodes", "1", "--perturb", "0.3"), "takes no --perturb"),
    (("demos", "pusht", "--episodes", "1", "--perturb", "-1"), "--perturb must be >= 0"),
    (("run", "--suite", "smoke", "--policy", TOY, "--executor", "dask"), "--executor must be one of local, ray"),
    (("bench", "--np-sweep", "8,x"), "--np-sweep wants numbers separated by commas"),
    (("bench", "--workers", "1,1.5"), "--workers wants integers"),
    (("bench", "--reps", "0"), "--reps must be at least 1"),
    (("bench", "--np", "1"), "INSPO needs at least 2 particles"),
    (("bench", "--methods", "drifting,nope"), "--methods: unknown method(s) nope"),
    (("bench", "--suite", "nope"), "unknown suite 'nope'"),
])
def test_bad_input_is_one_line_exit_2(cli, args: tuple[str, ...], message: str) -> None:
    code, _, err = cli(*args)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_corrupt_suite_file_is_refused(cli, isolated: Path) -> None:
    bad = isolated / "bad.toml"
    bad.write_text("name = 'x'\n[horizons\n")
    code, _, err = cli("run", "--suite", str(bad), "--policy", TOY)
    assert code == 2 and "not valid TOML" in err
    bad.write_text("name = 'x'\ntask = 'pusht'\nobs = 'state'\nmax_steps = 'many'\n")
    code, _, err = cli("run", "--suite", str(bad), "--policy", TOY)
    assert code == 2 and "suite file" in err


def test_corrupt_scene_file_is_refused(cli, isolated: Path) -> None:
    suite = isolated / "s.toml"
    (isolated / "s.json").write_text("{not json")
    suite.write_text("name='s'\ntask='pusht'\nobs='state'\nmax_steps=10\nscene_seed=0\nn_scenes=1\n"
                     "scenes_file='s.json'\nplan_margin=2.0\n[horizons]\nobserve=2\npredict=16\nexecute=8\n")
    code, _, err = cli("run", "--suite", str(suite), "--policy", TOY)
    assert code == 2 and "corrupt" in err


def test_unwritable_database_is_refused(cli, isolated: Path) -> None:
    blocker = isolated / "file"
    blocker.write_text("")
    code, _, err = cli("run", "--suite", "pusht", "--policy", TOY, "--scenes", "1",
                       "--db", f"sqlite:///{blocker}/sub/x.db")
    assert code == 2 and "database" in err and "Traceback" not in err
    code, _, err = cli("table", "--db", "notaurl")
    assert code == 2 and "not a database URL" in err


def _suite_with_steerer_defaults(where: Path, table: str) -> Path:
    suite = where / "tuned.toml"
    suite.write_text((Path(__file__).parents[1] / "suites" / "smoke.toml").read_text()
                     .replace('scenes_file = "', f'scenes_file = "{Path(__file__).parents[1] / "suites"}/')
                     + "\n" + table)
    return suite


def test_suite_steerer_defaults_apply_and_flags_win(isolated: Path) -> None:
    from inspo_bench.engine.worker import Recipe, Worker

    suite = _suite_with_steerer_defaults(isolated, "[steerers.inspo]\nlambda_c = 4.0\neta = 2.0\n")
    tuned = Worker(Recipe(str(suite), "inspo", {"np": 4}, TOY)).steerer.params()
    assert (tuned["lambda_c"], tuned["eta"], tuned["np"]) == (4.0, 2.0, 4)
    flagged = Worker(Recipe(str(suite), "inspo", {"eta": 0.5}, TOY)).steerer.params()
    assert (flagged["lambda_c"], flagged["eta"]) == (4.0, 0.5)
    assert Worker(Recipe(str(suite), "best_of_n", {}, TOY)).steerer.params()["lambda_c"] == 0.05


@pytest.mark.parametrize("table, message", [
    ("[steerers.magic]\nx = 1\n", "unknown steerer 'magic' under 'steerers'"),
    ("[steerers]\ninspo = 3\n", "one table per steerer"),
    ("[steerers.inspo]\nwarp = 9\n", "has no parameter 'warp'"),
    ("[steerers.inspo]\neta = -1.0\n", "--eta must be a positive finite number"),
])
def test_bad_suite_steerer_defaults_are_one_line_errors(cli, isolated: Path, table: str, message: str) -> None:
    suite = _suite_with_steerer_defaults(isolated, table)
    code, _, err = cli("run", "--suite", str(suite), "--steerer", "inspo", "--policy", TOY)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
