"""The paper's table layout from the database: Method, NFE, Param., Score, CR%, Time, Viol.

Beyond the paper: n/N episodes, Wilson 95% intervals for rates, and the nominal (constraints-off)
score of the same policy on the same scenes in parentheses.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import pandas as pd
from sqlalchemy import select
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from inspo_bench.core import registry
from inspo_bench.core.errors import UserError
from inspo_bench.core.spec import column_groups, paper_table, table_suites
from inspo_bench.core.steerer import traits
from inspo_bench.report.planning import PLANNER_KEYS, plan_summary
from inspo_bench.steer.config import declared
from inspo_bench.store.db import Episode, Run, planned, read_leases, row_values, run_state
from inspo_bench.store.identity import plays_as_today, variant_label

FORMATS = ("rich", "markdown", "latex", "csv", "json")
COLUMN_SETS = ("planner",)  # `table --columns planner`: what the planner did, from the per-step records


def steerer_info(steerer: str) -> Any:
    """The steerer's class (its label, table order and config), or None for one that no longer imports."""
    try:
        return registry.steerer_class(steerer)
    except UserError:
        return None


def param_columns(steerer: str) -> dict[str, str]:
    """Parameter name -> its label in the Param. column, as the steerer's config declares."""
    config = traits(steerer_info(steerer)).config
    if config is None:
        return {}
    return {f.name: f.metadata["column"] for f in declared(config) if f.metadata.get("column")}


def scene_set_label(scene_seed: Any) -> str:
    """'frozen' for the suite's frozen scenes, else the generated set's seed (held-out sets)."""
    return "frozen" if scene_seed is None or (isinstance(scene_seed, float) and math.isnan(scene_seed)) else \
        f"scene seed {int(scene_seed)}"


def score_label(task: str) -> str:
    """The task package's score column: Score (continuous) or SR (success rate)."""
    try:
        return registry.task_package(task).score_label
    except UserError:
        return "Score"


def counted(task: str, frame: pd.DataFrame) -> bool:
    """Whether a suite's rows read as counts, as the paper's Table III reports its 10 real trials: every run
    has exactly the task package's `count_trials` episodes."""
    try:
        trials = registry.task_package(task).count_trials
    except UserError:
        return False
    return bool(trials) and bool((frame["n"] == trials).all())


def count_rows(frame: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Table III's layout: Method, # Success, # Collision (episodes with any violation), Time per control step."""
    header = ["Method", "NFE", "Param.", "# Success", "# Collision", "Time [s]"]
    body = [[r["method"], str(r["nfe"]), r["param"], f"{r['success']}/{r['n']}", f"{r['violated']}/{r['n']}",
             f"{r['time_mean']:.3f} ± {r['time_std']:.3f}"] for _, r in frame.iterrows()]
    return header, body


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for a binomial rate, in [0, 1]."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def method_label(steerer: str, policy: str) -> str:
    """The steerer's label, naming the policy where it says {policy} ("Guided Flow"); an unsteered row is named
    after its policy ("Drifting Policy")."""
    label = traits(steerer_info(steerer), steerer).label
    name = policy.split(':')[-1].replace('_', ' ').title()
    return f"{name} Policy" if label == "Policy" else label.format(policy=name)


def format_param(name: str, value: Any) -> str:
    """`name=value` as tables and plots show it (floats without trailing zeros)."""
    return f"{name}={value:g}" if isinstance(value, float) else f"{name}={value}"


def differing_keys(params: Sequence[dict[str, Any]]) -> list[str]:
    """The parameter names whose values are not the same in all of `params`."""
    return sorted({k for p in params for k in p if len({repr(q.get(k)) for q in params}) > 1})


def param_label(steerer: str, params: dict[str, Any]) -> str:
    columns = param_columns(steerer)
    shown = [format_param(columns[k], v) for k, v in sorted(params.items()) if k in columns]
    return ", ".join(shown) or "--"


def _pooled_time(group: pd.DataFrame) -> tuple[float, float]:
    """Mean and std over all control steps, pooled exactly from per-episode means and stds."""
    n = group["control_steps"].astype(float)
    if n.sum() == 0:
        return (math.nan, math.nan)
    mean = float((n * group["plan_s_mean"]).sum() / n.sum())
    second = float((n * (group["plan_s_std"] ** 2 + group["plan_s_mean"] ** 2)).sum() / n.sum())
    return mean, math.sqrt(max(second - mean * mean, 0.0))


def _median(per_episode: pd.Series) -> float:
    times = [t for ts in per_episode for t in ts]
    return float(pd.Series(times).median()) if times else math.nan


def load_frames(engine: Engine, suite: str | None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The runs of `suite` (all: None) and their episodes; a run of an older task version, or of a suite file
    that has changed since, is left out."""
    with Session(engine) as session:
        query = select(Run)
        if suite:
            query = query.where(Run.suite.in_(table_suites(suite)))
        leases = read_leases(session)
        runs = pd.DataFrame([{**row_values(r), "planned": planned(leases.get(r.id)),
                              "state": run_state(r, leases.get(r.id))}
                             for r in session.scalars(query) if plays_as_today(r.config)])
        if runs.empty:
            return runs, pd.DataFrame()
        eps = pd.DataFrame([{**{k: v for k, v in row_values(e).items() if k != "extra"},
                             "plan_s": (e.extra or {}).get("plan_s", []), **plan_summary([e.extra])}
                            for e in session.scalars(select(Episode).where(Episode.run_id.in_(runs["id"].tolist())))])
    return runs, eps


def _pools(runs: pd.DataFrame, pool: bool) -> list[tuple[pd.Series, list[int], str, str]]:
    """(representative run, its run ids, scene-set label, scene-set identity) per table row: each run alone
    (identified by its stored scene-set id), or with `pool` the runs of one configuration on every generated
    scene set together (identified by their label; the frozen scenes stay apart)."""
    if not pool:
        return [(run, [int(run["id"])], scene_set_label(run["scene_seed"]), run["config"]["scenes"])
                for _, run in runs.iterrows()]
    groups: dict[Any, list[pd.Series]] = {}
    for _, run in runs.iterrows():
        frozen = scene_set_label(run["scene_seed"]) == "frozen"
        config = {k: v for k, v in run["config"].items() if k not in ("scenes", "scene_seed")}
        key = (frozen, int(run["id"]) if frozen else json.dumps(config, sort_keys=True, default=str))
        groups.setdefault(key, []).append(run)
    pooled = []
    for (frozen, _), members in groups.items():
        seeds = sorted(int(m["scene_seed"]) for m in members) if not frozen else []
        label = "frozen" if frozen else "scene seeds " + ", ".join(map(str, seeds)) + " pooled"
        identity = members[0]["config"]["scenes"] if len(members) == 1 else label
        pooled.append((members[0], [int(m["id"]) for m in members], label, identity))
    return pooled


def summary_frame(engine: Engine, suite: str | None = None, pool: bool = False) -> pd.DataFrame:
    """One row per (non-nominal) run with the paper's metrics; nominal runs feed the parentheses. With `pool`,
    a configuration's runs on the generated scene sets make one row (the held-out evidence pooled)."""
    runs, eps = load_frames(engine, suite)
    if runs.empty or eps.empty:
        return pd.DataFrame()
    done = eps[eps["status"] == "done"]
    # The parentheses are the unsteered policy's own nominal score (a nominal run of a steerer, e.g. INSPO with
    # the constraints off, is a diagnostic and must not stand in for it), from the same checkpoint: a database
    # may hold runs of a retrained policy beside the old one's.
    def same_policy(run: pd.Series, scene_set: str) -> tuple[Any, ...]:
        return run["suite"], run["policy"], run["checkpoint_sha256"], scene_set, run["nfe"]

    nominal: dict[tuple[Any, ...], float] = {}
    for run, ids, _, scenes in _pools(runs[runs["nominal"] & (runs["steerer"] == "none")], pool):
        group = done[done["run_id"].isin(ids)]
        if len(group):
            nominal[same_policy(run, scenes)] = float(group["task_score"].mean())
    rows = []
    for run, ids, scene_set, scenes in _pools(runs[~runs["nominal"]], pool):
        group = done[done["run_id"].isin(ids)]
        n = len(group)
        if n == 0:
            continue
        mean_t, std_t = _pooled_time(group)
        n_succ, n_viol = int(group["success"].sum()), int(group["violated"].sum())
        rows.append({
            "run_id": int(run["id"]), "run_ids": ids, "suite": run["suite"], "scene_set": scene_set,
            "table": paper_table(run["suite"]),
            "scene_seed": None if len(ids) > 1 else run["scene_seed"],
            "task": run["config"]["suite"]["task"], "obs": run["obs"],
            "method": method_label(run["steerer"], run["policy"]) + variant_label(run["config"]),
            "steerer": run["steerer"],
            "_param_key": _param_key(run["steerer"], run["params"]), "_params": run["params"],
            "_checkpoint": run["checkpoint_sha256"],
            "_order": traits(steerer_info(run["steerer"])).order,
            "policy": run["policy"], "nfe": run["nfe"], "param": param_label(run["steerer"], run["params"]),
            "param_base": param_label(run["steerer"], run["params"]),
            "variant": "", "variant_default": True,
            "n": n, "failed": int(eps["run_id"].isin(ids).sum()) - n, "planned": _planned(runs, ids),
            "unfinished": bool((runs[runs["id"].isin(ids)]["state"] != "finished").any()),
            "score": float(group["score"].mean()), "score_sd": float(group["score"].std(ddof=1)) if n > 1 else 0.0,
            "params": {**traits(steerer_info(run["steerer"])).introduced, **run["params"]},
            "nominal": nominal.get(same_policy(run, scenes), math.nan) if run["steerer"] == "none" else math.nan,
            "success": n_succ, "success_ci": wilson(n_succ, n),
            "cr": 100.0 * n_viol / n, "violated": n_viol, "cr_ci": wilson(n_viol, n),
            "time_mean": mean_t, "time_std": std_t, "time_median": _median(group["plan_s"]),
            "viol": float(group["violation_steps"].mean()),
            **{key: int(group[key].sum()) for key in PLANNER_KEYS},
        })
    if not rows:  # e.g. only nominal runs so far: nothing to show rows for
        return pd.DataFrame()
    frame = _label_differences(pd.DataFrame(rows))
    return frame.sort_values(["suite", "scene_set", "_order", "policy", "nfe", "_param_key", "param"]).drop(
        columns=["_order", "_param_key", "_params", "_checkpoint"])


def _planned(runs: pd.DataFrame, ids: list[int]) -> int | None:
    """How many episodes the row's runs planned, where their drivers recorded it (runs before leases: None)."""
    planned = runs[runs["id"].isin(ids)]["planned"]
    return None if planned.isna().any() else int(planned.sum())


def n_cell(row: pd.Series) -> str:
    """The n column: marked where the row's runs did not play every planned episode."""
    n, planned = int(row["n"]), row.get("planned")
    text = f"{n} of {int(planned)}" if planned is not None and not pd.isna(planned) and n < planned else f"{n}"
    if text == f"{n}" and row.get("unfinished", False):
        text += " (unfinished)"
    return text + (f" (+{row['failed']} failed)" if row["failed"] else "")


def suite_defaults(steerer: str, suite: str) -> dict[str, Any]:
    """The steerer's parameters when the suite's command line names none (the suite file's settings win)."""
    from inspo_bench.core.registry import make_steerer
    from inspo_bench.core.spec import load_suite

    try:
        return make_steerer(steerer, load_suite(suite), {}).params()
    except UserError:
        return {}


def _label_differences(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows that would read the same get what tells them apart in Param.: the parameters that differ (e.g.
    `max_radius=0`), and the checkpoint's sha256 prefix on every row of a policy the database holds runs of
    more than one checkpoint of (a retrained policy), so that no row of either checkpoint reads unlabelled.

    A stored run that predates a parameter had the value the steerer declares in `introduced`."""
    retrained = frame.groupby(["suite", "scene_set", "policy"], dropna=False)["_checkpoint"].transform(
        lambda sha: sha.nunique(dropna=False) > 1).astype(bool)
    keys = ["suite", "scene_set", "steerer", "policy", "nfe", "param"]
    for _, group in frame.groupby(keys, dropna=False):
        labelled = bool(retrained[group.index].any())
        if len(group) < 2 and not labelled:  # a row of its own, one checkpoint: nothing to tell apart
            continue
        introduced = traits(steerer_info(group["steerer"].iloc[0])).introduced
        params = {i: {**introduced, **p} for i, p in group["_params"].items()}
        differing = differing_keys(list(params.values()))
        if not differing and not labelled:  # the same parameters (another steerer version): nothing to add
            continue
        defaults = suite_defaults(group["steerer"].iloc[0], group["suite"].iloc[0])
        for i, p in params.items():
            extra = ", ".join([format_param(k, p.get(k)) for k in differing]
                              + ([f"ckpt {(frame.at[i, '_checkpoint'] or '?')[:12]}"] if retrained[i] else []))
            frame.at[i, "variant"] = extra
            frame.at[i, "variant_default"] = all(p.get(k) == defaults.get(k) for k in differing)
            frame.at[i, "param"] = extra if frame.at[i, "param"] == "--" else f"{frame.at[i, 'param']}, {extra}"
    return frame


def _param_key(steerer: str, params: dict[str, Any]) -> float:
    """Sort sweeps numerically (N_p 8 < 16 < 32), not as text."""
    columns = param_columns(steerer)
    values = [v for k, v in sorted(params.items()) if k in columns and isinstance(v, int | float)]
    return float(values[0]) if values else 0.0


def display_rows(frame: pd.DataFrame, score_label: str,
                 columns: tuple[str, ...] = ()) -> tuple[list[str], list[list[str]]]:
    header = ["Method", "NFE", "Param.", score_label, "CR%", "Time [s]", "Viol.", "Median [s]", "n",
              "Success (95% CI)", "CR 95% CI"]
    if "planner" in columns:
        header += ["No feasible", "Backup prev.", "Backup hold", "Evaded", "Unverified", "Non-finite", "Held back"]
    body = []
    for _, r in frame.iterrows():
        score = f"{r['score']:.1f}" + (f" ({r['nominal']:.1f})" if not math.isnan(r["nominal"]) else "")
        lo, hi = r["success_ci"]
        clo, chi = r["cr_ci"]
        body.append([r["method"], str(r["nfe"]), r["param"], score, f"{r['cr']:.0f}",
                     f"{r['time_mean']:.3f} ± {r['time_std']:.3f}", f"{r['viol']:.2f}", f"{r['time_median']:.3f}",
                     n_cell(r),
                     f"{r['success']}/{r['n']} [{100 * lo:.0f}, {100 * hi:.0f}]",
                     f"[{100 * clo:.0f}, {100 * chi:.0f}]"])
        if "planner" in columns:  # counts of control steps, over all of the run's control steps
            steps = max(int(r["control_steps"]), 1)
            body[-1] += [f"{r[k]} ({100 * r[k] / steps:.1f}%)" for k in
                         PLANNER_KEYS[1:]]
    return header, body


def side_by_side(frame: pd.DataFrame, score_label: str) -> tuple[list[str], list[list[str]]] | None:
    """The paper's layout for one table and scene set: Method, NFE, Param., then Score, CR%, Time and Viol. per
    column group (State | Image, or Not Rendered | Rendered), each row's nominal in parentheses; None unless
    both groups have runs. Rows at the suite's default settings only (a variant, e.g. `max_radius=0`, stays in
    the detailed tables)."""
    groups = column_groups(str(frame["table"].iloc[0]), set(frame["suite"]))
    if not groups:
        return None
    frame = frame[frame["variant_default"].astype(bool)]
    keys = ("method", "nfe", "param_base")
    header = ["Method", "NFE", "Param."] + [f"{label} {col}" for _, label in groups
                                             for col in (score_label, "CR%", "Time [s]", "Viol.")]
    cells: dict[tuple[Any, ...], dict[str, tuple[int, list[str]]]] = {}
    for _, r in frame.iterrows():
        score = f"{r['score']:.1f}" + (f" ({r['nominal']:.1f})" if not math.isnan(r["nominal"]) else "")
        found = cells.setdefault(tuple(r[k] for k in keys), {})
        if r["suite"] not in found or found[r["suite"]][0] < r["run_id"]:  # the newest run of a setting
            time_cell = f"{r['time_mean']:.3f} ± {r['time_std']:.3f}"
            found[r["suite"]] = (int(r["run_id"]), [score, f"{r['cr']:.0f}", time_cell, f"{r['viol']:.2f}"])
    body = [[str(v) for v in key] + [c for suite, _ in groups for c in (found[suite][1] if suite in found
                                                                        else ["--"] * 4)]
            for key, found in cells.items()]
    return header, body


def to_markdown(header: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def to_latex(header: list[str], body: list[list[str]]) -> str:
    def esc(cell: str) -> str:
        return cell.replace("%", r"\%").replace("±", r"$\pm$").replace("_", r"\_")

    lines = [r"\begin{tabular}{l c l | " + "c" * (len(header) - 3) + "}", r"\toprule",
             " & ".join(esc(h) for h in header) + r" \\", r"\midrule"]
    lines += [" & ".join(esc(c) for c in row) + r" \\" for row in body]
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines)


def _flat(frame: pd.DataFrame) -> pd.DataFrame:
    out = frame.copy()
    for col in ("success_ci", "cr_ci"):
        out[col + "_lo"] = out[col].map(lambda ci: ci[0])
        out[col + "_hi"] = out[col].map(lambda ci: ci[1])
    return out.drop(columns=["success_ci", "cr_ci"])


def to_csv(frame: pd.DataFrame) -> str:
    """One line per row; dicts and lists (params, run_ids) as JSON, so any CSV reader gets parseable cells."""
    out = _flat(frame)
    for col in out.columns:
        if out[col].map(lambda v: isinstance(v, dict | list | tuple)).any():
            out[col] = out[col].map(lambda v: json.dumps(v, default=str) if isinstance(v, dict | list | tuple) else v)
    return out.to_csv(index=False)


def to_json(frame: pd.DataFrame) -> str:
    """The rows as a JSON list of objects (what `--format json` prints)."""
    return _flat(frame).to_json(orient="records", indent=1, default_handler=str) + "\n"
