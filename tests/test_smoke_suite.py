"""The smoke suite through every steerer with the shipped policies, then the table (as users' CI would)."""

from __future__ import annotations

import pytest

STEERERS = [("none", ()), ("none", ("--policy", "diffusion", "--nfe", "10")), ("best_of_n", ()),
            ("projection", ()), ("guided", ("--nfe", "10")), ("inspo", ("--np", "8")), ("cem", ("--np", "8"))]


@pytest.mark.parametrize("steerer, extra", STEERERS)
def test_every_steerer_runs_the_smoke_suite(cli, steerer: str, extra: tuple[str, ...]) -> None:
    code, out, err = cli("run", "--suite", "smoke", "--steerer", steerer, *extra)
    assert code == 0, err
    assert "2 episodes played" in out


def test_smoke_table_lists_every_method(cli) -> None:
    for steerer, extra in STEERERS:
        assert cli("run", "--suite", "smoke", "--steerer", steerer, *extra)[0] == 0
    code, md, _ = cli("table", "--suite", "smoke", "--format", "markdown")
    assert code == 0
    for label in ("Drifting Policy", "Diffusion Policy", "Best-of-N", "Action Projection", "Guided Diffusion",
                  "INSPO", "CEM"):
        assert label in md


def test_comma_lists_make_one_run_per_value(cli, isolated) -> None:
    from sqlalchemy import create_engine, text

    code, out, _ = cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "4,8", "--scenes", "1")
    assert code == 0 and out.count("1 episodes played") == 2
    with create_engine(f"sqlite:///{isolated / 'test.db'}").connect() as conn:
        params = [row[0] for row in conn.execute(text("select params from runs order by id"))]
    assert ['"np": 4' in p for p in params] == [True, False] and '"np": 8' in params[1]
