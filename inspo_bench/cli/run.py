"""`inspo-bench run`: one run per combination of comma-list values; the steerer flags come from the configs.

Every parameter declared in a registered steerer's config is a flag (`lambda_c` -> `--lambda-c`) that
takes one value or a comma list; the runs are the cartesian product of all lists given.
"""

from __future__ import annotations

import inspect
import json
from functools import partial
from typing import Annotated, Any

import typer

from inspo_bench import registry
from inspo_bench.cli.app import DbOption, DeviceOption, app, out, progress_bar
from inspo_bench.errors import UserError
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


def steerer_parameters() -> dict[str, str]:
    """Parameter name -> help text, over every registered steerer (a shared name keeps its first help)."""
    found: dict[str, str] = {}
    for name in registry.STEERERS:
        steerer_cls = registry.steerer_class(name)
        for f in declared(steerer_cls.Config):
            found.setdefault(f.name, f"{f.metadata['help']} Comma list: a sweep.")
    return found


def run(suite: str, steerer: str = "none", policy: str | None = None, n_scenes: int | None = None,
        scene_seed: int | None = None, workers: int = 1, nominal: bool = False, nfe: str | None = None,
        param: list[str] | None = None, executor: str = "local", ray_address: str | None = None,
        db_url: str | None = None, fast: bool = False, device: str = "cpu", **steerer_options: str | None) -> None:
    """Run (or resume) a suite through a steerer, one database row per episode; comma lists sweep."""
    from inspo_bench.runs import run_suite

    if n_scenes is not None and n_scenes < 1:
        raise UserError("--scenes must be at least 1")
    combos = sweep(steerer_options, parse_params(param or []))
    for nfe_value in numbers("nfe", nfe) or [None]:
        for params in combos:
            label = ", ".join(f"{k}={v}" for k, v in params.items()) + (f" nfe={nfe_value}" if nfe_value else "")
            _run_one(suite, steerer, params, policy, n_scenes, scene_seed, workers, nominal, db_url, nfe_value,
                     label, partial(run_suite, executor=executor, ray_address=ray_address, fast=fast,
                                                  device=device))


def _option(name: str, annotation: Any, default: Any) -> inspect.Parameter:
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation)


def _signature() -> inspect.Signature:
    """run's fixed options, then one `--flag` per steerer parameter."""
    fixed = [
        _option("suite", Annotated[str, typer.Option("--suite", help="Suite name or path to a suite TOML file.")],
                inspect.Parameter.empty),
        _option("steerer", Annotated[str, typer.Option("--steerer", help=" | ".join(registry.STEERERS) +
                                                       " (or module:Class).")], "none"),
        _option("policy", Annotated[str | None, typer.Option("--policy", help="Policy name (default: the "
                                                             "steerer's), or module:factory.")], None),
        _option("n_scenes", Annotated[int | None, typer.Option("--scenes", help="First N scenes (default: all).")],
                None),
        _option("scene_seed", Annotated[int | None, typer.Option("--scene-seed", help="Use generated scene set S.")],
                None),
        _option("workers", Annotated[int, typer.Option("--workers", help="Episode processes (1 = serial).")], 1),
        _option("nominal", Annotated[bool, typer.Option("--nominal", help="Constraints off: the nominal "
                                                        "reference.")], False),
        _option("nfe", Annotated[str | None, typer.Option("--nfe", help="Multi-step policies: sampler steps "
                                                          "(Diffusion: 100 DDPM, fewer DDIM). Comma list.")], None),
        _option("param", Annotated[list[str] | None, typer.Option("--param", help="A module:Class steerer's "
                                                                  "parameter KEY=VALUE.")], None),
        _option("executor", Annotated[str, typer.Option("--executor", help="local (processes here) | ray "
                                                        "(a Ray cluster).")], "local"),
        _option("ray_address", Annotated[str | None, typer.Option("--ray-address", help="Ray cluster (default "
                                                                  "$RAY_ADDRESS; 'auto': the running one; none: "
                                                                  "start a local one).")], None),
        _option("db_url", DbOption, None),
        _option("fast", Annotated[bool, typer.Option("--fast", help="The policy's U-Net as compiled GEMMs, "
                                                     "INSPO's iterations as compiled graphs "
                                                     "(docs/latency.md): a run of its own.")], False),
        _option("device", DeviceOption, "cpu"),
    ]
    derived = [_option(name, Annotated[str | None, typer.Option(f"--{flag_name(name)}", help=text)], None)
               for name, text in steerer_parameters().items()]
    return inspect.Signature([*fixed, *derived])


run.__signature__ = _signature()  # type: ignore[attr-defined]
run.__annotations__ = {p.name: p.annotation for p in run.__signature__.parameters.values()}  # type: ignore
app.command(name="run")(run)


def _run_one(suite: str, steerer: str, params: dict[str, Any], policy: str | None, n_scenes: int | None,
             scene_seed: int | None, workers: int, nominal: bool, db_url: str | None, nfe: Any, label: str,
             run_suite: Any) -> None:
    tally = {"n": 0, "score": 0.0, "viol": 0, "failed": 0}
    progress = progress_bar()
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
