"""What the planner did, from the per-control-step records a run stores (`episodes.extra.plan_info`).

Per run: control steps with no feasible particle, steps that ran a verified backup (by kind) or an
unverified fallback, steps where some particle went non-finite or had a step held back; per violating
episode, the control step whose actions first broke a constraint and what the planner knew then.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from inspo_bench.steer.inspo import EVADE, HOLD, PARTICLE, PREVIOUS, UNVERIFIED

BACKUP_KINDS = {PARTICLE: "feasible particle", PREVIOUS: "previous plan (verified)",
                HOLD: "holding chunk (verified)", UNVERIFIED: "fallback particle (nothing verified)",
                EVADE: "evasive chunk (verified): evaded"}
MODEL_ERROR, DEAD_END = "model error", "dead end"  # why a violating episode's first violating plan ran

PLANNER_KEYS = ("control_steps", "no_feasible", "backup_previous", "backup_hold", "backup_evade", "unverified",
                "nonfinite_steps", "held_steps")  # what `plan_summary` counts, in the table's column order


def _column(extra: dict[str, Any] | None, key: str) -> list[Any]:
    return list(((extra or {}).get("plan_info") or {}).get(key) or [])


def plan_summary(extras: Iterable[dict[str, Any] | None]) -> dict[str, int]:
    """Counts over all control steps of the given episodes (keys absent from a steerer's records count 0)."""
    totals = dict.fromkeys(PLANNER_KEYS, 0)
    for extra in extras:
        steps = len((extra or {}).get("plan_s") or [])
        totals["control_steps"] += steps
        totals["no_feasible"] += sum(n == 0 for n in _column(extra, "n_feasible"))
        backups = _column(extra, "backup")
        totals["backup_previous"] += backups.count(PREVIOUS)
        totals["backup_hold"] += backups.count(HOLD)
        totals["backup_evade"] += backups.count(EVADE)
        totals["unverified"] += backups.count(UNVERIFIED)
        totals["nonfinite_steps"] += sum(bool(n) for n in _column(extra, "nonfinite"))
        totals["held_steps"] += sum(bool(n) for n in _column(extra, "held_back"))
    return totals


def mean_iterations(extras: Iterable[dict[str, Any] | None]) -> float | None:
    """A steerer's iterations per control step on average (INSPO's and CEM's: their batched forward passes;
    what CEM's `--iters` is set to, to match an INSPO run), or None for a steerer that records none."""
    counts = [n for extra in extras for n in _column(extra, "iterations")]
    return sum(counts) / len(counts) if counts else None


def violation_reason(extra: dict[str, Any] | None) -> tuple[int | None, str, str]:
    """(first violating control step, counted from 1; the cause: MODEL_ERROR when its plan was judged feasible
    on the rollout model, DEAD_END when nothing was; why its plan ran) for a violating episode."""
    steps = (extra or {}).get("violating_control_steps") or []
    if not steps:
        return None, "-", "not recorded (run made before violating steps were stored)"
    k = steps[0]
    record = {key: values[k - 1] for key, values in ((extra or {}).get("plan_info") or {}).items()
              if len(values) >= k}
    if "backup" in record:
        what = BACKUP_KINDS.get(record["backup"], f"backup {record['backup']}")
        detail = f"{what}; {record.get('n_feasible')} feasible particles after {record.get('iterations')} iterations"
        if record.get("nonfinite"):
            detail += f"; {record['nonfinite']} particles non-finite"
        return k, DEAD_END if record["backup"] == UNVERIFIED else MODEL_ERROR, detail
    if "feasible" in record:
        return (k, MODEL_ERROR, "plan feasible on the rollout model") if record["feasible"] else \
            (k, DEAD_END, "plan infeasible on the rollout model")
    return k, "-", "unsteered"
