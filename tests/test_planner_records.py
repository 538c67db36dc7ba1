"""What the planner did is visible per run: `show` counts its fallbacks and explains each violating episode,
`table --columns planner` adds the counts as columns."""

from __future__ import annotations

import re


def test_show_counts_fallbacks_and_explains_violations(cli) -> None:
    # Steps too small to escape a region: control steps without a feasible particle are certain.
    args = ("run", "--suite", "smoke", "--steerer", "inspo", "--np", "4", "--kmax", "3", "--eta", "1e-6")
    assert cli(*args)[0] == 0
    code, out, err = cli("show", "1")
    assert code == 0, err
    counts = re.search(r"control steps (\d+): no feasible particle (\d+), ran the previous plan (\d+), "
                       r"the holding chunk (\d+), an evasive chunk (\d+), an unverified fallback (\d+); "
                       r"some particle non-finite (\d+), held back (\d+)", out)
    assert counts is not None, out
    total, no_feasible, previous, hold, evade, unverified, nonfinite, held = map(int, counts.groups())
    assert total > 0 and no_feasible > 0 and previous + hold + evade + unverified == no_feasible
    assert nonfinite == held == 0
    if "violating episodes" in out:
        assert "first violating plan" in out and "feasible particles after" in out
        assert "model error" in out or "dead end" in out


def test_table_planner_columns(cli) -> None:
    assert cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "4", "--kmax", "3")[0] == 0
    code, out, err = cli("table", "--suite", "smoke", "--columns", "planner", "--format", "markdown")
    assert code == 0, err
    assert all(column in out for column in ("No feasible", "Backup hold", "Evaded", "Non-finite", "Held back"))
    code, _, err = cli("table", "--columns", "colour")
    assert code == 2 and "--columns must be among planner" in err
