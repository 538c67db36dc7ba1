"""Commands that read results back: table, show, bench."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from inspo_bench.cli.app import DbOption, DeviceOption, app, out, print_table, progress_bar
from inspo_bench.cli.run import numbers
from inspo_bench.core.errors import UserError
from inspo_bench.core.home import results_dir


@app.command()
def table(
    suite: Annotated[str | None, typer.Option("--suite", help="Only this suite.")] = None,
    fmt: Annotated[str, typer.Option("--format", help="rich | markdown | latex | csv | json (csv and json "
                                                     "with run ids)")] = "rich",
    out_path: Annotated[Path | None, typer.Option("--out", help="Also write the table to this file.")] = None,
    columns: Annotated[str | None, typer.Option("--columns", help="Extra columns: planner (control steps with no "
                                                "feasible particle, verified backups, unverified fallbacks, "
                                                "non-finite particles, steps held back).")] = None,
    pool: Annotated[bool, typer.Option("--pool", help="One row per configuration over all its generated scene "
                                                      "sets (held-out evidence pooled); frozen runs stay apart.")]
    = False,
    db_url: DbOption = None,
) -> None:
    """Render the paper-style results table from the database."""
    from inspo_bench.report import tables
    from inspo_bench.store import db

    if fmt not in tables.FORMATS:
        raise UserError(f"--format must be one of {', '.join(tables.FORMATS)}, got '{fmt}'")
    extra = _names(columns or "")
    if set(extra) - set(tables.COLUMN_SETS):
        raise UserError(f"--columns must be among {', '.join(tables.COLUMN_SETS)}, got '{columns}'")
    frame = tables.summary_frame(db.open_existing(db_url), suite, pool)
    if frame.empty:
        raise UserError(f"no finished episodes of a constrained run{f' for suite {suite}' if suite else ''} in "
                        f"{db.safe_url(db.resolve_url(db_url))} (nominal runs only fill the parentheses)")
    if fmt in ("csv", "json"):
        parts = [tables.to_csv(frame) if fmt == "csv" else tables.to_json(frame)]
        sys.stdout.write(parts[0])
    else:
        groups = list(frame.groupby(["suite", "scene_set"], sort=False))
        parts = [_render_paper(name, scene_set, group, fmt) for (name, scene_set), group in
                 frame.groupby(["table", "scene_set"], sort=False)]
        parts = [p for p in parts if p]
        parts += [_render(name, scene_set, group, fmt, extra, titled=len(groups) + len(parts) > 1)
                  for (name, scene_set), group in groups]
    if out_path is not None:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        out_path.write_text("\n\n".join(p.rstrip("\n") for p in parts) + "\n")


def _render_paper(name: str, scene_set: str, group: Any, fmt: str) -> str:
    """One paper table and scene set in its two column groups (State | Image, or Not Rendered | Rendered), when
    both have runs ('' otherwise)."""
    from inspo_bench.core.spec import column_groups
    from inspo_bench.report import tables

    paired = tables.side_by_side(group, tables.score_label(group["task"].iloc[0]))
    if paired is None:
        return ""
    labels = " | ".join(label for _, label in column_groups(name, set(group["suite"])))
    title = f"{name}: {labels}" + ("" if scene_set == "frozen" else f" ({scene_set})")
    return _emit(title, *paired, fmt, titled=True)


def _emit(title: str, header: list[str], body: list[list[str]], fmt: str, titled: bool) -> str:
    """Print one table (rich) or write it out; returns its Markdown or LaTeX text."""
    from inspo_bench.report import tables

    if fmt == "rich":
        print_table(title, header, body)
        return tables.to_markdown(header, body)
    rendered = tables.to_markdown(header, body) if fmt == "markdown" else tables.to_latex(header, body)
    if titled:  # several tables in one output: each under its title, a blank line after it
        rendered = (f"**{title}**\n\n" if fmt == "markdown" else f"% {title}\n") + rendered + "\n"
    sys.stdout.write(rendered + "\n")
    return rendered


def _render(name: str, scene_set: str, group: Any, fmt: str, extra: tuple[str, ...], titled: bool) -> str:
    """One suite and scene set: printed (rich) or written out; returns its Markdown or LaTeX text."""
    from inspo_bench.report import tables

    title = f"{name} ({group['obs'].iloc[0]}" + ("" if scene_set == "frozen" else f", {scene_set}") + ")"
    task = group["task"].iloc[0]
    if tables.counted(task, group) and not extra:
        header, body = tables.count_rows(group)
    else:
        header, body = tables.display_rows(group, tables.score_label(task), extra)
    return _emit(title, header, body, fmt, titled)


def _names(raw: str) -> tuple[str, ...]:
    """A comma list of names, blanks dropped ('a, b,' -> ('a', 'b'))."""
    return tuple(name for name in (part.strip() for part in raw.split(",")) if name)


def _ints(flag: str, raw: str) -> tuple[int, ...]:
    values = numbers(flag, raw)
    if not values or not all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        raise UserError(f"--{flag} wants integers separated by commas, got '{raw}'")
    return tuple(values)


@app.command()
def bench(
    suite: Annotated[str, typer.Option("--suite", help="Suite whose first scenes are recorded.")] = "pusht",
    n_scenes: Annotated[int, typer.Option("--scenes", help="Recorded episodes.")] = 4,
    steps: Annotated[int, typer.Option("--steps", help="Recorded planning calls per episode.")] = 12,
    reps: Annotated[int, typer.Option("--reps", help="Timed passes over all recorded calls.")] = 3,
    warmup: Annotated[int, typer.Option("--warmup", help="Untimed calls before timing each method.")] = 3,
    threads: Annotated[int, typer.Option("--threads", help="Torch threads while timing.")] = 2,
    np_: Annotated[int, typer.Option("--np", help="INSPO particles for the method comparison.")] = 32,
    np_sweep: Annotated[str, typer.Option("--np-sweep", help="INSPO particle counts for the scaling curve.")]
    = "8,16,32,64,128,256",
    workers: Annotated[str, typer.Option("--workers", help="Worker counts for the throughput curve.")] = "1,2",
    throughput_scenes: Annotated[int, typer.Option("--throughput-scenes", help="Episodes per throughput point.")]
    = 10,
    fast: Annotated[bool, typer.Option("--fast", help="Also time every method on the --fast path (the "
                                       "compiled GEMM U-Net, INSPO's compiled graphs), beside its eager row.")] = False,
    device: DeviceOption = "cpu",
    methods: Annotated[str, typer.Option("--methods", help="Compared methods, a comma list of drifting, diffusion, "
                                         "flow, guided-10, guided-100, best-of-n, projection (default: all); "
                                         "INSPO always runs.")] = "",
    out_dir: Annotated[Path | None, typer.Option("--out", help="Directory for the CSV, Markdown, JSON and PNG "
                                                "files (default $INSPO_HOME/bench).")] = None,
) -> None:
    """Time every steerer's planning call on recorded problems: latency, ratios, INSPO's limit, scaling."""
    from inspo_bench.analysis.bench import BenchConfig, run_benchmark, stage_count
    from inspo_bench.report import benchmark

    config = BenchConfig(suite=suite, scenes=n_scenes, steps=steps, reps=reps, warmup=warmup, threads=threads,
                         np=np_, np_sweep=_ints("np-sweep", np_sweep), workers=_ints("workers", workers),
                         throughput_scenes=throughput_scenes, fast=fast, device=device,
                         methods=_names(methods))
    config.validate()
    stages = stage_count(config)
    with progress_bar() as progress:
        bar = progress.add_task("bench", total=stages, info="")
        started = [0]

        def on_stage(text: str) -> None:  # called as each stage starts; the previous one is then done
            progress.update(bar, completed=started[0], description=text)
            started[0] += 1

        report = run_benchmark(config, on_stage)
        progress.update(bar, completed=stages, description="bench done")
    for title, (header, body) in (("Planning time per control step", benchmark.latency_rows(report)),
                                  (f"INSPO against N_p ({suite})", benchmark.scaling_rows(report)),
                                  ("Episode throughput", benchmark.throughput_rows(report))):
        print_table(title, header, body)
    for line in benchmark.summary_lines(report):
        out.print(line, highlight=False)
    out.print(f"machine: {report.machine['cpu']}, {report.machine['host']}, {threads} torch threads")
    for path in benchmark.write_files(report, out_dir or results_dir() / "bench"):
        out.print(f"wrote {path}")


@app.command()
def show(run_id: Annotated[int, typer.Argument(help="Run id (see `inspo-bench runs`).")],
         db_url: DbOption = None) -> None:
    """Show one run's configuration, provenance and episodes."""
    from sqlalchemy import select
    from sqlalchemy.orm import Session

    from inspo_bench.store import db

    engine = db.open_existing(db_url)
    with Session(engine) as session:
        run_row = session.get(db.Run, run_id)
        if run_row is None:
            raise UserError(f"no run {run_id} in {db.safe_url(db.resolve_url(db_url))}")
        episodes = list(session.scalars(select(db.Episode).where(db.Episode.run_id == run_id)
                                        .order_by(db.Episode.scene_index)))
        lease = db.read_leases(session).get(run_id)
    info = Table(title=f"run {run_id}", show_header=False)
    for key in ("suite", "steerer", "params", "policy", "checkpoint_sha256", "nominal", "scene_seed", "nfe",
                "status", "git_rev", "host", "created_at", "finished_at", "config_hash"):
        info.add_row(key, db.run_state(run_row, lease) if key == "status" else str(db.row_values(run_row)[key]))
    info.add_row("versions", ", ".join(f"{k} {v}" for k, v in run_row.versions.items()))
    out.print(info)
    eps = Table(title=f"{len(episodes)} episodes")
    for col in ("scene", "seed", "status", "score", "task score", "success", "violated", "viol. steps", "steps",
                "plan s (mean ± std)", "wall s", "error"):
        eps.add_column(col)
    for e in episodes:
        eps.add_row(str(e.scene_index), str(e.seed), e.status, _num(e.score), _num(e.task_score), str(e.success),
                    str(e.violated), str(e.violation_steps), str(e.steps),
                    f"{_num(e.plan_s_mean, 4)} ± {_num(e.plan_s_std, 4)}", _num(e.wall_s),
                    (e.error or "").splitlines()[0] if e.error else "")
    out.print(eps)
    _planner_records(episodes)


def _planner_records(episodes: list) -> None:
    """What the planner did over the run, and why each violating episode violated."""
    from inspo_bench.report.planning import mean_iterations, plan_summary, violation_reason

    done = [e for e in episodes if e.status == "done"]
    totals = plan_summary(e.extra for e in done)
    iterations = mean_iterations(e.extra for e in done)
    out.print(f"control steps {totals['control_steps']}: no feasible particle {totals['no_feasible']}, "
              f"ran the previous plan {totals['backup_previous']}, the holding chunk {totals['backup_hold']}, "
              f"an evasive chunk {totals['backup_evade']}, an unverified fallback {totals['unverified']}; "
              f"some particle non-finite {totals['nonfinite_steps']}, held back {totals['held_steps']}",
              highlight=False)
    if iterations is not None:
        out.print(f"iterations per control step: {iterations:.2f} on average (batched forward passes)")
    violating = [e for e in done if e.violated]
    if violating:
        print_table(f"{len(violating)} violating episodes",
                    ["scene", "viol. steps", "first violating plan", "cause", "why"],
                    [[str(e.scene_index), str(e.violation_steps), *map(str, violation_reason(e.extra))]
                     for e in violating])


def _num(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"




@app.command()
def compare(
    run_a: Annotated[int, typer.Argument(help="Run id A (see `table --format csv` or `show`).")],
    run_b: Annotated[int, typer.Argument(help="Run id B, on the same scene set.")],
    db_url: DbOption = None,
) -> None:
    """Paired comparison of two runs on their shared scenes: McNemar's exact test, bootstrap score CI."""
    from inspo_bench.report.compare import compare_runs, comparison_rows, summary_line
    from inspo_bench.store import db

    result = compare_runs(db.open_existing(db_url), run_a, run_b)
    print_table(f"run {run_a} vs run {run_b}", *comparison_rows(result))
    out.print(summary_line(result), highlight=False)
