"""The Typer app, its consoles and progress bars, and `main`: user mistakes become one line and exit code 2."""

from __future__ import annotations

import contextlib
import signal
import sys
import time
from collections.abc import Iterator
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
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
DeviceOption = Annotated[str, typer.Option("--device", help="cpu | cuda | cuda:N: where the policy, rollout model, "
                                                            "cost and steerer compute; the simulator stays on the "
                                                            "CPU (docs/latency.md).")]


LOG_EVERY_S = 30.0  # a progress line this often when stderr is a log file, not a terminal


class LoggedProgress(Progress):
    """A rich progress bar on a terminal; in a log file (background jobs) a plain line every LOG_EVERY_S
    seconds instead, since a bar that cannot redraw shows nothing until it ends."""

    def __init__(self, *columns: Any, **kwargs: Any) -> None:
        super().__init__(*columns, **kwargs)
        self._logged_at = time.monotonic()

    def update(self, task_id: TaskID, **kwargs: Any) -> None:
        super().update(task_id, **kwargs)
        self._log_line(task_id)

    def advance(self, task_id: TaskID, advance: float = 1) -> None:
        super().advance(task_id, advance)
        self._log_line(task_id)

    def _log_line(self, task_id: TaskID) -> None:
        now = time.monotonic()
        if self.console.is_terminal or now - self._logged_at < LOG_EVERY_S:
            return
        self._logged_at = now
        task = self._tasks[task_id]
        done = f"{task.completed:.0f}" + (f"/{task.total:.0f}" if task.total else "")
        self.console.print(f"{task.description}: {done}  {task.elapsed or 0:.0f} s  {task.fields.get('info', '')}",
                           highlight=False)


def progress_bar() -> Progress:
    return LoggedProgress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                          TimeElapsedColumn(), TimeRemainingColumn(), TextColumn("{task.fields[info]}"),
                          console=err, transient=False)


def print_table(title: str, header: list[str], body: list[list[str]]) -> None:
    table = Table(title=title)
    for col in header:
        table.add_column(col)
    for row in body:
        table.add_row(*row)
    out.print(table)


ARGV: list[str] = []  # the arguments of this invocation, recorded in checkpoint cards


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; user mistakes become one line on stderr and exit code 2."""
    ARGV[:] = sys.argv[1:] if argv is None else argv
    try:
        with _sigterm_as_interrupt():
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


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (kill, a batch scheduler) stops a run as Ctrl-C does: run status saved, workers stopped."""
    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread (an embedding application): leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupted() -> int:
    err.print("interrupted: finished episodes are saved; re-run the same command to resume")
    return 130


def _fail(message: str) -> int:
    err.print(f"[red]error:[/red] {message.splitlines()[0] if message else 'failed'}", highlight=False,
              soft_wrap=True)
    return 2


def entry() -> None:
    sys.exit(main())
