"""The `inspo-bench` command line: thin commands that parse, validate and call library functions."""

from __future__ import annotations

import contextlib
import json
import sys
from functools import partial
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from inspo_bench.errors import UserError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Benchmark inference-time steering of generative robot policies under constraints.")
# Wide output when piped or captured, so tables written to files are not wrapped at 80 columns.
out = Console(width=None if sys.stdout.isatty() else 220)
err = Console(stderr=True)

DbOption = Annotated[str | None, typer.Option("--db", help="SQLAlchemy URL (default $INSPO_DB or "
                                                            "sqlite:///results/inspo.db).")]


def _progress() -> Progress:
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), TimeRemainingColumn(), TextColumn("{task.fields[info]}"),
                    console=err, transient=False)


def _parse_params(items: list[str]) -> dict[str, Any]:
    params: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise UserError(f"--param wants KEY=VALUE, got '{item}'")
        try:
            params[key.replace("-", "_")] = json.loads(raw)
        except json.JSONDecodeError:
            params[key.replace("-", "_")] = raw
    return params


@app.command()
def suites() -> None:
    """List the benchmark suites and their settings."""
    from inspo_bench.spec import list_suites, load_suite

    table = Table(title="Suites")
    for col in ("name", "task", "obs", "scenes", "observe/predict/execute", "max steps", "description"):
        table.add_column(col)
    for path in list_suites():
        s = load_suite(str(path))
        hz = s.horizons
        table.add_row(s.name, s.task, s.obs, str(s.n_scenes), f"{hz.observe}/{hz.predict}/{hz.execute}",
                      str(s.max_steps), s.description)
    out.print(table)


@app.command()
def scenes(
    suite: Annotated[str, typer.Argument(help="Suite (or its task's) name, e.g. pusht.")],
    seed: Annotated[int | None, typer.Option("--seed", help="Scene seed; omit for the suite's frozen scenes.")] = None,
    n: Annotated[int, typer.Option("--n", help="Number of scenes.")] = 50,
    fmt: Annotated[str, typer.Option("--format", help="table | json (json prints only the scene data).")] = "table",
    workers: Annotated[int, typer.Option("--workers", help="Processes for generation.")] = 1,
) -> None:
    """Print (generating and caching if needed) a deterministic scene set."""
    from inspo_bench.scenestore import frozen_scenes, generated_scenes
    from inspo_bench.spec import load_suite, scenes_json

    if fmt not in ("table", "json"):
        raise UserError(f"--format must be table or json, got '{fmt}'")
    if n < 1 or workers < 1:
        raise UserError("--n and --workers must be at least 1")
    spec = load_suite(suite)
    if seed is None:
        found, _ = frozen_scenes(spec, n)
    else:
        with _progress() as progress:
            bar = progress.add_task(f"scenes {spec.task} seed {seed}", total=n, info="")
            found = generated_scenes(spec.task, seed, n, workers, lambda _s: progress.advance(bar))
            progress.update(bar, completed=n)
    if fmt == "json":
        sys.stdout.write(scenes_json(spec.task, spec.scene_seed if seed is None else seed, found) + "\n")
        return
    table = Table(title=f"{spec.task} scenes ({'frozen' if seed is None else f'seed {seed}'})")
    for col in ("index", "seed", "start (agent xy, block xy, angle)", "regions"):
        table.add_column(col)
    for s in found:
        regions = "; ".join(_region_text(r.to_dict()) for r in s.regions)
        table.add_row(str(s.index), str(s.seed), ", ".join(f"{v:.1f}" for v in s.init_state), regions)
    out.print(table)


def _region_text(r: dict[str, Any]) -> str:
    c = f"({r['center'][0]:.0f}, {r['center'][1]:.0f})"
    return f"circle {c} r={r['radius']:.0f}" if r["kind"] == "circle" else \
        f"rect {c} {2 * r['half'][0]:.0f}x{2 * r['half'][1]:.0f}"


@app.command()
def demos(
    task: Annotated[str, typer.Argument(help="Task with a scripted expert, e.g. pusht.")],
    episodes: Annotated[int, typer.Option("--episodes", help="Expert episodes to attempt.")] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Dataset seed (start states and expert noise).")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="Processes.")] = 2,
    out_path: Annotated[Path | None, typer.Option("--out", help="npz path (default results/demos/...).")] = None,
) -> None:
    """Generate an expert demonstration dataset and report the expert's success rate."""
    from inspo_bench import demos as demo_lib

    demo_lib.check_request(task, episodes, workers)
    path = out_path or Path("results/demos") / f"{task}-{episodes}-seed{seed}.npz"
    stats = {"ok": 0, "n": 0}

    with _progress() as progress:
        bar = progress.add_task(f"demos {task}", total=episodes, info="")

        def on_episode(ep: dict[str, Any]) -> None:
            stats["n"] += 1
            stats["ok"] += int(ep["success"])
            progress.update(bar, advance=1, info=f"success {stats['ok']}/{stats['n']}")

        summary = demo_lib.generate(task, episodes, seed, workers, path, on_episode)
    out.print(f"expert success {summary['succeeded']}/{summary['attempted']} ({100 * summary['rate']:.1f}%), "
              f"{summary['steps']} steps kept, {summary['seconds']:.0f} s -> {summary['path']}")


def _values(flag: str, raw: str | None) -> list[Any]:
    """'8,16,32' -> [8, 16, 32]; numbers stay numbers, anything unparsable is a one-line error."""
    if raw is None:
        return []
    values = []
    for item in raw.split(","):
        try:
            values.append(json.loads(item.strip()))
        except json.JSONDecodeError:
            raise UserError(f"--{flag.replace('_', '-')} wants numbers separated by commas, got '{raw}'") from None
        if not isinstance(values[-1], int | float) or isinstance(values[-1], bool):
            raise UserError(f"--{flag.replace('_', '-')} wants numbers separated by commas, got '{raw}'")
    return values


def _sweep(options: dict[str, str | None], extra: dict[str, Any]) -> list[dict[str, Any]]:
    """The cartesian product of every comma list (flag names are parameter names): one dict per run."""
    combos: list[dict[str, Any]] = [dict(extra)]
    for flag, raw in options.items():
        values = _values(flag, raw)
        if values:
            combos = [{**c, flag: v} for c in combos for v in values]
    return combos


@app.command()
def run(
    suite: Annotated[str, typer.Option("--suite", help="Suite name or path to a suite TOML file.")],
    steerer: Annotated[str, typer.Option("--steerer", help="none | best_of_n | projection | guided | inspo")] = "none",
    policy: Annotated[str | None, typer.Option("--policy", help="Policy name (default: the steerer's).")] = None,
    n_scenes: Annotated[int | None, typer.Option("--scenes", help="First N scenes (default: all).")] = None,
    scene_seed: Annotated[int | None, typer.Option("--scene-seed", help="Use generated scene set S.")] = None,
    workers: Annotated[int, typer.Option("--workers", help="Episode processes (1 = serial).")] = 1,
    nominal: Annotated[bool, typer.Option("--nominal", help="Constraints off: the nominal reference.")] = False,
    nfe: Annotated[str | None, typer.Option("--nfe", help="Diffusion policy steps (100 DDPM, fewer DDIM).")] = None,
    np_: Annotated[str | None, typer.Option("--np", help="INSPO particles N_p.")] = None,
    kmin: Annotated[str | None, typer.Option("--kmin", help="INSPO minimum iterations.")] = None,
    kmax: Annotated[str | None, typer.Option("--kmax", help="INSPO maximum iterations.")] = None,
    eta: Annotated[str | None, typer.Option("--eta", help="INSPO step size.")] = None,
    lambda_reg: Annotated[str | None, typer.Option("--lambda-reg", help="Noise regularizer weight.")] = None,
    lambda_c: Annotated[str | None, typer.Option("--lambda-c", help="Hinge weight per violation unit.")] = None,
    fallback: Annotated[str | None, typer.Option("--fallback", help="INSPO when nothing is feasible.")] = None,
    n: Annotated[str | None, typer.Option("--n", help="Best-of-N samples.")] = None,
    w: Annotated[str | None, typer.Option("--w", help="Guidance strength.")] = None,
    smooth: Annotated[str | None, typer.Option("--smooth", help="Projection smoothness weight.")] = None,
    relin: Annotated[str | None, typer.Option("--relin", help="Projection re-linearizations.")] = None,
    param: Annotated[list[str] | None, typer.Option("--param", help="Extra steerer parameter KEY=VALUE.")] = None,
    executor: Annotated[str, typer.Option("--executor", help="local (processes here) | ray (a Ray cluster).")]
    = "local",
    ray_address: Annotated[str | None, typer.Option("--ray-address", help="Ray cluster (default $RAY_ADDRESS; "
                                                     "'auto': the running one; none: start a local one).")] = None,
    db_url: DbOption = None,
) -> None:
    """Run (or resume) a suite through a steerer, one database row per episode; comma lists sweep."""
    from inspo_bench.evaluate import run_suite

    if n_scenes is not None and n_scenes < 1:
        raise UserError("--scenes must be at least 1")
    extra = _parse_params(param or [])
    if fallback is not None:
        extra["fallback"] = fallback
    combos = _sweep({"np": np_, "kmin": kmin, "kmax": kmax, "eta": eta, "lambda_reg": lambda_reg,
                     "lambda_c": lambda_c, "n": n, "w": w, "smooth": smooth, "relin": relin}, extra)
    nfes = _values("nfe", nfe) or [None]
    for nfe_value in nfes:
        for params in combos:
            label = ", ".join(f"{k}={v}" for k, v in params.items()) + (f" nfe={nfe_value}" if nfe_value else "")
            _run_one(suite, steerer, params, policy, n_scenes, scene_seed, workers, nominal, db_url, nfe_value,
                     label, partial(run_suite, executor=executor, ray_address=ray_address))


def _run_one(suite: str, steerer: str, params: dict[str, Any], policy: str | None, n_scenes: int | None,
             scene_seed: int | None, workers: int, nominal: bool, db_url: str | None, nfe: Any, label: str,
             run_suite: Any) -> None:
    tally = {"n": 0, "score": 0.0, "viol": 0, "failed": 0}
    progress = _progress()
    bar = None

    def on_start(run_id: int, todo: int) -> None:
        nonlocal bar
        progress.start()  # only once names, numbers, scenes and the database have been validated
        bar = progress.add_task(f"run {run_id}: {suite} / {steerer} {label}".strip(), total=todo, info="")

    def on_episode(result: Any) -> None:
        tally["n"] += 1
        tally["score"] += result.score
        tally["viol"] += int(result.violated)
        tally["failed"] += int(result.status == "failed")
        info = f"score {tally['score'] / tally['n']:.1f}  CR {100 * tally['viol'] / tally['n']:.0f}%"
        progress.update(bar, advance=1, info=info + (f"  failed {tally['failed']}" if tally["failed"] else ""))

    try:
        summary = run_suite(suite, steerer, params, policy, n_scenes, scene_seed, workers, nominal, db_url,
                            on_start, on_episode, nfe=nfe)
    finally:
        progress.stop()
    out.print(f"run {summary.run_id}: {summary.played} episodes played, {summary.skipped} already done"
              + (f", {summary.failed} failed (see `inspo-bench show {summary.run_id}`)" if summary.failed else ""))


@app.command()
def train(
    task: Annotated[str, typer.Option("--task", help="Task whose demonstrations to learn from.")] = "pusht",
    obs: Annotated[str, typer.Option("--obs", help="Observation kind.")] = "state",
    policy: Annotated[str, typer.Option("--policy", help="drifting | diffusion")] = "drifting",
    minutes: Annotated[float, typer.Option("--minutes", help="Wall-time budget.")] = 30.0,
    steps: Annotated[int, typer.Option("--steps", help="Step budget (whichever ends first).")] = 1_000_000,
    batch: Annotated[int, typer.Option("--batch", help="Observations per step.")] = 64,
    group: Annotated[int, typer.Option("--group", help="Drifting: generated chunks per observation (G).")] = 8,
    grouping: Annotated[str, typer.Option("--grouping", help="Drifting groups: timestep | chunk.")] = "timestep",
    lr: Annotated[float, typer.Option("--lr", help="Peak learning rate (cosine decay).")] = 3e-4,
    dims: Annotated[str, typer.Option("--dims", help="UNet channel widths, comma separated.")] = "32,64,128",
    eval_every: Annotated[int, typer.Option("--eval-every", help="Steps between evaluations (0: none).")] = 1000,
    eval_episodes: Annotated[int, typer.Option("--eval-episodes", help="Held-out episodes per evaluation.")] = 5,
    final_episodes: Annotated[int, typer.Option("--final-episodes", help="Held-out episodes at the end.")] = 20,
    seed: Annotated[int, typer.Option("--seed", help="Training seed.")] = 0,
    dataset: Annotated[str, typer.Option("--dataset", help="Demonstrations npz (default: shipped).")] = "",
    out_path: Annotated[Path | None, typer.Option("--out", help="Checkpoint path (default: shipped place).")] = None,
    init: Annotated[str, typer.Option("--init", help="Continue from this checkpoint (same kind and widths).")] = "",
) -> None:
    """Train a Drifting or Diffusion policy on the expert demonstrations (EMA weights + card)."""
    from inspo_bench.policies.train import TrainConfig
    from inspo_bench.policies.train import train as run_training

    try:
        down_dims = tuple(int(d) for d in dims.split(","))
    except ValueError:
        raise UserError(f"--dims wants comma-separated integers, got '{dims}'") from None
    cfg = TrainConfig(task=task, obs=obs, kind=policy, dataset=dataset, minutes=minutes, max_steps=steps,
                      batch=batch, group=group, grouping=grouping, lr=lr, down_dims=down_dims,
                      eval_every=eval_every, eval_episodes=eval_episodes, final_eval_episodes=final_episodes,
                      seed=seed, init=init, command="inspo-bench " + " ".join(_ARGV))
    progress = _progress()
    bar = progress.add_task(f"train {policy}", total=steps if steps < 1_000_000 else None, info="")
    last_eval = {"score": float("nan")}

    def on_log(rec: dict[str, Any]) -> None:
        last_eval["score"] = rec.get("eval_score", last_eval["score"])
        info = f"loss {rec['loss']:.4f}  {rec['samples_per_s']:.0f} obs/s  eval {last_eval['score']:.1f}"
        progress.update(bar, completed=rec["step"], info=info)
        if not err.is_terminal and (rec["step"] % 100 == 0 or "eval_score" in rec):
            err.print(f"step {rec['step']} {rec['seconds']:.0f}s {info}", highlight=False)

    with progress if err.is_terminal else contextlib.nullcontext():
        card = run_training(cfg, out_path, on_log)
    out.print(f"{card['checkpoint']}: {card['steps']} steps, {card['seconds']:.0f} s, {card['parameters']} params, "
              f"held-out score {card['heldout_score']['mean_task_score']:.1f} over "
              f"{card['heldout_score']['episodes']} episodes")


@app.command()
def table(
    suite: Annotated[str | None, typer.Option("--suite", help="Only this suite.")] = None,
    fmt: Annotated[str, typer.Option("--format", help="rich | markdown | latex | csv")] = "rich",
    out_path: Annotated[Path | None, typer.Option("--out", help="Also write the table to this file.")] = None,
    db_url: DbOption = None,
) -> None:
    """Render the paper-style results table from the database."""
    from inspo_bench import db
    from inspo_bench.report import tables

    if fmt not in tables.FORMATS:
        raise UserError(f"--format must be one of {', '.join(tables.FORMATS)}, got '{fmt}'")
    frame = tables.summary_frame(db.open_db(db_url), suite)
    if frame.empty:
        raise UserError(f"no finished episodes of a constrained run{f' for suite {suite}' if suite else ''} in "
                        f"{db.safe_url(db.resolve_url(db_url))} (nominal runs only fill the parentheses)")
    for name, group in frame.groupby("suite", sort=False):
        header, body = tables.display_rows(group, "Score" if group["task"].iloc[0] == "pusht" else "SR")
        if fmt == "rich":
            rich_table = Table(title=f"{name} ({group['obs'].iloc[0]})")
            for col in header:
                rich_table.add_column(col)
            for row in body:
                rich_table.add_row(*row)
            out.print(rich_table)
            rendered = tables.to_markdown(header, body)
        else:
            rendered = tables.to_csv(group) if fmt == "csv" else (
                tables.to_markdown(header, body) if fmt == "markdown" else tables.to_latex(header, body))
            sys.stdout.write(rendered + "\n")
        if out_path is not None:
            out_path.parent.mkdir(parents=True, exist_ok=True)
            out_path.write_text(rendered + "\n")


def _ints(flag: str, raw: str) -> tuple[int, ...]:
    values = _values(flag, raw)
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
    out_dir: Annotated[Path, typer.Option("--out", help="Directory for the CSV, Markdown, JSON and PNG files.")]
    = Path("results/bench"),
) -> None:
    """Time every steerer's planning call on recorded problems: latency, ratios, INSPO's limit, scaling."""
    from inspo_bench.bench import BenchConfig, run_benchmark, stage_count
    from inspo_bench.report import benchmark

    config = BenchConfig(suite=suite, scenes=n_scenes, steps=steps, reps=reps, warmup=warmup, threads=threads,
                         np=np_, np_sweep=_ints("np-sweep", np_sweep), workers=_ints("workers", workers),
                         throughput_scenes=throughput_scenes)
    config.validate()
    stages = stage_count(config)
    with _progress() as progress:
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
        rich_table = Table(title=title)
        for col in header:
            rich_table.add_column(col)
        for row in body:
            rich_table.add_row(*row)
        out.print(rich_table)
    for line in benchmark.summary_lines(report):
        out.print(line, highlight=False)
    out.print(f"machine: {report.machine['cpu']}, {report.machine['host']}, {threads} torch threads")
    for path in benchmark.write_files(report, out_dir):
        out.print(f"wrote {path}")


@app.command()
def show(run_id: Annotated[int, typer.Argument(help="Run id (see `table`).")], db_url: DbOption = None) -> None:
    """Show one run's configuration, provenance and episodes."""
    from sqlalchemy import select
    from sqlalchemy.orm import Session

    from inspo_bench import db

    engine = db.open_db(db_url)
    with Session(engine) as session:
        run_row = session.get(db.Run, run_id)
        if run_row is None:
            raise UserError(f"no run {run_id} in {db.safe_url(db.resolve_url(db_url))}")
        episodes = list(session.scalars(select(db.Episode).where(db.Episode.run_id == run_id)
                                        .order_by(db.Episode.scene_index)))
    info = Table(title=f"run {run_id}", show_header=False)
    for key in ("suite", "steerer", "params", "policy", "checkpoint_sha256", "nominal", "scene_seed", "nfe",
                "status", "git_rev", "host", "created_at", "finished_at", "config_hash"):
        info.add_row(key, str(getattr(run_row, key)))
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


def _num(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


_ARGV: list[str] = []  # the arguments of this invocation, recorded in checkpoint cards


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; user mistakes become one line on stderr and exit code 2."""
    _ARGV[:] = sys.argv[1:] if argv is None else argv
    try:
        code = app(args=argv, prog_name="inspo-bench", standalone_mode=False)
    except UserError as exc:
        return _fail(str(exc))
    except typer.Exit as exc:
        return exc.exit_code
    except (KeyboardInterrupt, typer.Abort):
        return _interrupted()
    except Exception as exc:
        # Typer's (vendored) click usage errors: bad option values, missing arguments, unknown commands.
        if getattr(exc, "exit_code", None) == 2 and hasattr(exc, "format_message"):
            return _fail(exc.format_message())
        raise
    if code == 130:  # typer turns Ctrl-C into exit code 130 and returns it
        return _interrupted()
    return code if isinstance(code, int) else 0


def _interrupted() -> int:
    err.print("interrupted: finished episodes are saved; re-run the same command to resume")
    return 130


def _fail(message: str) -> int:
    err.print(f"[red]error:[/red] {message.splitlines()[0] if message else 'failed'}", highlight=False,
              soft_wrap=True)
    return 2


def entry() -> None:
    sys.exit(main())
