"""`inspo-bench run`: one run per combination of comma-list values (or per entry of a plan file); every run of
the sweep is checked before the first episode plays. The steerer flags come from the steerers' configs.

Every parameter declared in a registered steerer's config is a flag (`lambda_c` -> `--lambda-c`) that
takes one value or a comma list; the runs are the cartesian product of all lists given.
"""

from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import Annotated, Any

import typer

from inspo_bench.cli.app import EXIT_INCOMPLETE, DbOption, DeviceOption, app, err, out, print_table, progress_bar
from inspo_bench.core import registry
from inspo_bench.core.errors import UserError
from inspo_bench.engine.plans import RunSpec, read_plan
from inspo_bench.steer.config import declared, flag_name


def parse_params(items: list[str]) -> dict[str, Any]:
    """--param KEY=VALUE (for a `module:Class` steerer's own parameters); VALUE is JSON or a plain string."""
    params: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise UserError(f"--param wants KEY=VALUE, got '{item}'")
        params[key.replace("-", "_")] = _scalar(raw)
    return params


def _scalar(raw: str) -> Any:
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        return raw


def numbers(flag: str, raw: str | None) -> list[Any]:
    """'8,16,32' -> [8, 16, 32]; anything that is not a number is a one-line error."""
    if raw is None:
        return []
    values = [_scalar(item.strip()) for item in raw.split(",")]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        raise UserError(f"--{flag_name(flag)} wants numbers separated by commas, got '{raw}'")
    return values


def sweep(options: dict[str, str | None], extra: dict[str, Any]) -> list[dict[str, Any]]:
    """The cartesian product of every comma list (numbers stay numbers, words stay words): one dict per run."""
    combos: list[dict[str, Any]] = [dict(extra)]
    for name, raw in options.items():
        if raw is not None:
            combos = [{**c, name: _scalar(v.strip())} for c in combos for v in raw.split(",")]
    return combos


def steerer_parameters() -> dict[str, tuple[str, str]]:
    """Parameter name -> (help text with each steerer's default, help panel), over every registered steerer."""
    takers: dict[str, list[tuple[str, Any]]] = {}
    helps: dict[str, str] = {}
    for name in registry.STEERERS:
        for f in declared(registry.steerer_class(name).Config):
            takers.setdefault(f.name, []).append((name, f.default))
            helps.setdefault(f.name, f.metadata["help"])
    found = {}
    for param, steerers in takers.items():
        defaults = ", ".join(f"{s} {_shown(d)}" for s, d in steerers)
        panel = f"Steerer {steerers[0][0]}" if len(steerers) == 1 else "Steerers " + ", ".join(s for s, _ in steerers)
        found[param] = (f"{helps[param]} Comma list: a sweep. Default: {defaults} (a suite may set its own).", panel)
    return found


def _shown(value: Any) -> str:
    return json.dumps(value) if isinstance(value, str | bool) or value is None else str(value)


def run(suite: str | None = None, steerer: str = "none", policy: str | None = None, n_scenes: int | None = None,
        scene_seed: int | None = None, workers: int = 1, nominal: bool = False, nfe: str | None = None,
        param: list[str] | None = None, executor: str = "local", ray_address: str | None = None,
        db_url: str | None = None, fast: bool = False, device: str = "cpu", plan: Path | None = None,
        dry_run: bool = False, **steerer_options: str | None) -> None:
    """Run (or resume) a suite through a steerer, one database row per episode; comma lists sweep; --plan runs
    a plan file's list of runs. Exit code 3 when an episode failed or a run did not finish."""
    from inspo_bench.engine.runs import prepare_run

    if plan is not None:
        specs = _plan_specs(plan, suite, steerer_options, param)
    elif suite is None:
        raise UserError("run needs --suite (or --plan FILE.toml)")
    else:
        specs = _command_specs(suite, steerer, policy, n_scenes, scene_seed, nominal, nfe, fast, device,
                               steerer_options, param)
    prepared = []
    with _checking(len(specs)) as check:
        for spec in specs:  # every run of the sweep checked before the first episode of any
            prepared.append(prepare_run(spec.suite, spec.steerer, spec.params, spec.policy, spec.n_scenes,
                                        spec.scene_seed, workers, spec.nominal, db_url, spec.nfe, executor,
                                        spec.fast, spec.device, keep_worker=len(specs) == 1 and not dry_run,
                                        open_database=not dry_run))
            check()
    if dry_run:
        _list_planned(prepared, specs)
        return
    if any(spec.fast for spec in specs):
        err.print("--fast: the first planning calls of each worker compile the network (minutes on a 2-core CPU: "
                  "about 4 min on smoke); no episode's time includes it")
    incomplete = [_play_one(p, spec.label, workers, executor, ray_address) for p, spec in zip(prepared, specs,
                                                                                                strict=True)]
    if len(specs) > 1:
        out.print(f"{len(specs)} runs: {len(specs) - sum(incomplete)} complete, {sum(incomplete)} not")
    if any(incomplete):
        raise typer.Exit(EXIT_INCOMPLETE)


def _list_planned(prepared: list[Any], specs: list[RunSpec]) -> None:
    """--dry-run: what each run would play, nothing played or written."""
    from inspo_bench.engine.runs import stored_progress

    body = []
    for p, spec in zip(prepared, specs, strict=True):
        run_id, done = stored_progress(p)
        body.append(["new" if run_id is None else str(run_id), p.label, spec.label or "--",
                     f"{done}/{len(p.scenes)}", str(len(p.scenes) - done)])
    print_table(f"{len(specs)} runs checked (dry run: nothing played)", ["run", "suite / steerer", "settings",
                                                                          "done", "to play"], body)


def _command_specs(suite: str, steerer: str, policy: str | None, n_scenes: int | None, scene_seed: int | None,
                   nominal: bool, nfe: str | None, fast: bool, device: str, steerer_options: dict[str, str | None],
                   param: list[str] | None) -> list[RunSpec]:
    combos = sweep(steerer_options, parse_params(param or []))
    return [RunSpec(suite, steerer, params, policy, n_scenes, scene_seed, nominal, nfe_value, fast, device)
            for nfe_value in numbers("nfe", nfe) or [None] for params in combos]


def _plan_specs(plan: Path, suite: str | None, steerer_options: dict[str, str | None],
                param: list[str] | None) -> list[RunSpec]:
    given = (["--suite"] if suite is not None else []) + [f"--{flag_name(k)}" for k, v in steerer_options.items()
                                                          if v is not None] + (["--param"] if param else [])
    if given:
        raise UserError(f"--plan names every run itself: leave out {', '.join(given)}")
    return read_plan(plan)


class _checking:
    """A short bar while a sweep's runs are checked (loading each policy and simulator takes a moment)."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.progress = progress_bar() if total > 1 and err.is_terminal else None

    def __enter__(self) -> Any:
        if self.progress is None:
            return lambda: None
        self.progress.start()
        task = self.progress.add_task("checking the runs", total=self.total, info="")
        return lambda: self.progress.advance(task)

    def __exit__(self, *exc: Any) -> None:
        if self.progress is not None:
            self.progress.stop()


def _option(name: str, annotation: Any, default: Any) -> inspect.Parameter:
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation)


def _fixed_options() -> list[inspect.Parameter]:
    text = {
        "suite": "Suite name or path to a suite TOML file.",
        "steerer": " | ".join(registry.STEERERS) + " (or module:Class); `inspo-bench steerers` lists them.",
        "policy": "Policy name (default: the steerer's), or module:factory; `inspo-bench policies` lists them.",
        "n_scenes": "First N scenes (default: all).",
        "scene_seed": "Use generated scene set S (0 to 2^32 - 1) instead of the frozen scenes.",
        "workers": "Episode processes (1 = serial).",
        "nominal": "Constraints off: the nominal reference.",
        "nfe": "Multi-step policies: sampler steps (Diffusion: 100 DDPM, fewer DDIM). Comma list.",
        "param": "A module:Class steerer's parameter KEY=VALUE.",
        "executor": "local (processes here) | ray (a Ray cluster).",
        "ray_address": "Ray cluster (default $RAY_ADDRESS; 'auto': the running one; none: start a local one).",
        "fast": "The policy's U-Net as compiled GEMMs, INSPO's iterations as compiled graphs (docs/latency.md): "
                "a run of its own.",
        "plan": "A plan file (plans/*.toml): its list or grid of runs, checked first, one exit code.",
        "dry_run": "Check every run and list what each would play (run id, episodes done, to play); play nothing.",
    }

    def opt(name: str, kind: Any, default: Any, *flags: str) -> inspect.Parameter:
        return _option(name, Annotated[kind, typer.Option(*flags, help=text[name])], default)

    return [
        opt("suite", str | None, None, "--suite"), opt("steerer", str, "none", "--steerer"),
        opt("policy", str | None, None, "--policy"), opt("n_scenes", int | None, None, "--n-scenes", "--scenes"),
        opt("scene_seed", int | None, None, "--scene-seed"), opt("workers", int, 1, "--workers"),
        opt("nominal", bool, False, "--nominal/--no-nominal"), opt("nfe", str | None, None, "--nfe"),
        opt("param", list[str] | None, None, "--param"), opt("executor", str, "local", "--executor"),
        opt("ray_address", str | None, None, "--ray-address"), _option("db_url", DbOption, None),
        opt("fast", bool, False, "--fast/--no-fast"), _option("device", DeviceOption, "cpu"),
        opt("plan", Path | None, None, "--plan"), opt("dry_run", bool, False, "--dry-run"),
    ]


def _signature() -> inspect.Signature:
    """run's fixed options, then one `--flag` per steerer parameter, in a help panel per steerer."""
    derived = [_option(name, Annotated[str | None, typer.Option(f"--{flag_name(name)}", help=text,
                                                                 rich_help_panel=panel)], None)
               for name, (text, panel) in steerer_parameters().items()]
    return inspect.Signature([*_fixed_options(), *derived])


run.__signature__ = _signature()  # type: ignore[attr-defined]
run.__annotations__ = {p.name: p.annotation for p in run.__signature__.parameters.values()}  # type: ignore
app.command(name="run")(run)


def _play_one(prepared: Any, label: str, workers: int, executor: str, ray_address: str | None) -> bool:
    """Play one checked run with a bar on a terminal, a line per episode otherwise; True if it did not finish."""
    from inspo_bench.engine.runs import play_prepared

    tally = {"n": 0, "score": 0.0, "viol": 0, "failed": 0, "todo": 0, "run": 0}
    logging = not err.is_terminal
    progress = None if logging else progress_bar()
    bar = None

    def on_start(run_id: int, todo: int) -> None:
        nonlocal bar
        tally["todo"], tally["run"] = todo, run_id
        if progress is not None:
            progress.start()
            bar = progress.add_task(f"run {run_id}: {prepared.label} {label}".strip(), total=todo, info="")
        else:
            err.print(f"run {run_id}: {prepared.label} {label}: {todo} episodes to play".replace("  ", " "))

    def on_episode(result: Any) -> None:
        tally["n"] += 1
        tally["score"] += result.score
        tally["viol"] += int(result.violated)
        tally["failed"] += int(result.status == "failed")
        info = f"score {tally['score'] / tally['n']:.1f}  CR {100 * tally['viol'] / tally['n']:.0f}%"
        if progress is not None:
            progress.update(bar, advance=1, info=info + (f"  failed {tally['failed']}" if tally["failed"] else ""))
        else:
            err.print(f"run {tally['run']}: scene {result.scene_index} ({tally['n']}/{tally['todo']}) "
                      f"{result.status}, score {result.score:.1f}, violated {'yes' if result.violated else 'no'}, "
                      f"{result.wall_s:.1f} s")

    try:
        summary = play_prepared(prepared, workers, on_start, on_episode, executor, ray_address)
    finally:
        if progress is not None:
            progress.stop()
    mean = f", mean score {tally['score'] / tally['n']:.1f}, CR {100 * tally['viol'] / tally['n']:.0f}%" \
        if tally["n"] else ""
    out.print(f"run {summary.run_id}: {summary.played} episodes played, {summary.skipped} already done{mean}"
              + (f", {summary.failed} failed (see `inspo-bench show {summary.run_id}`)" if summary.failed else ""))
    return summary.failed > 0 or not summary.complete

