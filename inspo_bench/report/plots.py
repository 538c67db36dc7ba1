"""The paper's trade-offs as plots (matplotlib, no display): score against planning time, CR against N_p,
CR and score against the guidance strength w; one figure per suite and scene set, from `summary_frame`."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from inspo_bench.report.tables import differing_keys, format_param

Z95 = 1.96


def score_ci(row: pd.Series) -> float:
    """Half-width of the 95% CI of the mean score (normal approximation over episodes)."""
    return Z95 * row["score_sd"] / math.sqrt(row["n"]) if row["n"] > 1 else 0.0


SCORE_RANGE = (0.0, 100.0)


def score_bars(rows: pd.DataFrame) -> list[list[float]]:
    """Error bars (below, above) of the 95% CI, cut at the score's range: a mean of 2 with a half-width of 10
    reaches 0, not -8."""
    half = rows.apply(score_ci, axis=1)
    low = [min(h, s - SCORE_RANGE[0]) for h, s in zip(half, rows["score"], strict=True)]
    high = [min(h, SCORE_RANGE[1] - s) for h, s in zip(half, rows["score"], strict=True)]
    return [[max(v, 0.0) for v in low], [max(v, 0.0) for v in high]]


def tradeoff(frame: pd.DataFrame, title: str, score_label: str, path: Path) -> Path:
    """Score (95% CI) against median planning time per control step, one point per table row."""
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    colours: dict[str, str] = {}
    # rows told apart by a parameter outside the Param. column: at its default they join the method's
    # plain series, away from it (e.g. an ablation) they get hollow markers in the method's colour
    frame = frame.assign(series=frame["variant"].where(~frame["variant_default"].astype(bool), ""))
    for (method, series), rows in frame.groupby(["method", "series"], sort=False):
        colour = colours.setdefault(method, f"C{len(colours)}")
        ax.errorbar(rows["time_median"], rows["score"], yerr=score_bars(rows), fmt="o", capsize=3,
                    color=colour, mfc="none" if series else colour,
                    label=f"{method} ({series})" if series else method)
        for _, r in rows.iterrows():
            text = r["param"].removesuffix(", " + r["variant"]) if r["variant"] else r["param"]
            if text not in ("--", r["variant"]):
                ax.annotate(text, (r["time_median"], r["score"]), textcoords="offset points", xytext=(5, 4),
                            fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("planning time per control step, median [s] (log)")
    ax.set_ylabel(f"{score_label} (95% CI)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def sweep(frame: pd.DataFrame, steerer: str, key: str, xlabel: str, title: str, score_label: str,
          path: Path) -> Path | None:
    """CR and score against one swept parameter of one steerer (a line per NFE and per other parameter that
    differs between its rows); None if nothing is swept."""
    rows = frame[frame["steerer"] == steerer].copy()
    rows["x"] = [p.get(key) for p in rows["params"]]
    rows = rows[rows["x"].notna()]
    if rows["x"].nunique() < 2:
        return None
    others = [k for k in differing_keys(list(rows["params"])) if k != key]
    several_nfe = rows["nfe"].nunique() > 1
    rows["line"] = [", ".join(([f"NFE {nfe}"] if several_nfe else []) + [format_param(k, p.get(k)) for k in others])
                    for nfe, p in zip(rows["nfe"], rows["params"], strict=True)]
    fig, (cr_ax, score_ax) = plt.subplots(1, 2, figsize=(9, 3.6))
    for label, group in rows.sort_values("x").groupby("line", sort=False):
        cr_ax.plot(group["x"], group["cr"], "o-", label=label or None)
        score_ax.errorbar(group["x"], group["score"], yerr=score_bars(group), fmt="o-", capsize=3,
                          label=label or None)
    for ax, ylabel in ((cr_ax, "CR [%]"), (score_ax, score_label)):
        ax.set_xscale("log" if rows["x"].min() > 0 and rows["x"].max() / rows["x"].min() > 20 else "linear")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if rows["line"].nunique() > 1:
            ax.legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def suite_plots(frame: pd.DataFrame, name: str, score_label: str, folder: Path) -> list[Path]:
    """Every plot that the rows of one suite and scene set support."""
    stem = name.replace(" ", "_").replace(",", "")
    made = [tradeoff(frame, f"{name}: score against planning time", score_label, folder / f"{stem}_tradeoff.png")]
    for steerer, key, xlabel, what in (("inspo", "np", "N_p", "INSPO particles"),
                                       ("guided", "w", "guidance strength w", "guidance strength")):
        path = sweep(frame, steerer, key, xlabel, f"{name}: {what}", score_label,
                     folder / f"{stem}_{steerer}_{key}.png")
        if path is not None:
            made.append(path)
    return made


def _save(fig: plt.Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
