"""Commands that list what exists: runs in the database, registered policies and steerers."""

from __future__ import annotations

import csv
import io
import json
import sys
from typing import Annotated, Any

import typer

from inspo_bench.cli.app import DbOption, app, print_table
from inspo_bench.core import registry
from inspo_bench.core.errors import UserError
from inspo_bench.core.steerer import traits

LIST_FORMATS = ("rich", "json", "csv")
RUN_COLUMNS = ("id", "suite", "steerer", "params", "policy", "nominal", "scene_seed", "nfe", "finished", "planned",
               "status", "created")


@app.command()
def runs(
    suite: Annotated[str | None, typer.Option("--suite", help="Only this suite.")] = None,
    status: Annotated[str | None, typer.Option("--status", help="Only runs in this state: running | stale | "
                                               "finished | incomplete | interrupted.")] = None,
    fmt: Annotated[str, typer.Option("--format", help="rich | json | csv")] = "rich",
    db_url: DbOption = None,
) -> None:
    """List the runs in the database: id, what ran, episodes finished of planned, status (the ids `show`,
    `compare`, `figure` and `video` take)."""
    from inspo_bench.store import db

    if fmt not in LIST_FORMATS:
        raise UserError(f"--format must be one of {', '.join(LIST_FORMATS)}, got '{fmt}'")
    rows = [r for r in db.list_runs(db.open_existing(db_url), suite) if status is None or r["status"] == status]
    if fmt == "json":
        sys.stdout.write(json.dumps(rows, indent=1, default=str) + "\n")
    elif fmt == "csv":
        sys.stdout.write(_csv(rows))
    else:
        print_table(f"{len(rows)} runs", [c.replace("_", " ") for c in RUN_COLUMNS],
                    [[_cell(r[c]) for c in RUN_COLUMNS] for r in rows])


def _csv(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(RUN_COLUMNS)
    for r in rows:
        writer.writerow([json.dumps(r[c]) if isinstance(r[c], dict) else ("" if r[c] is None else r[c])
                         for c in RUN_COLUMNS])
    return buffer.getvalue()


def _cell(value: Any) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k}={v}" for k, v in value.items()) or "--"
    return "--" if value is None else str(value)


@app.command()
def steerers() -> None:
    """List the registered steerers with their parameters and defaults (`run --steerer NAME --PARAM V`)."""
    body = []
    for name in registry.STEERERS:
        steerer = registry.steerer_class(name)
        params = [f"--{f.name.replace('_', '-')} {f.default}" for f in _fields(steerer)]
        aliases = [a for a, target in registry.STEERER_ALIASES.items() if target == name]
        found = traits(steerer, name)
        body.append([name + (f" ({', '.join(aliases)})" if aliases else ""), found.label, found.default_policy,
                     " ".join(params) or "--"])
    print_table("Steerers (or module:Class)", ["name", "method", "default policy", "parameters (defaults)"], body)


def _fields(steerer: Any) -> list[Any]:
    from inspo_bench.steer.config import declared

    config = traits(steerer).config
    return [] if config is None else declared(config)


@app.command()
def policies() -> None:
    """List the registered policies, their kinds and the suites that ship a checkpoint for each."""
    from inspo_bench.core.spec import list_suites, load_suite
    from inspo_bench.engine.worker import takes_nfe

    shipped: dict[str, list[str]] = {}
    for path in list_suites():
        suite = load_suite(str(path))
        for name in suite.policies:
            shipped.setdefault(name, []).append(suite.name)
    body = [[name, "nfe (multi-step)" if takes_nfe(name) else "one step", ", ".join(shipped.get(name, [])) or "--"]
            for name in registry.POLICIES]
    print_table("Policies (or module:factory)", ["name", "sampling", "suites with a checkpoint"], body)

