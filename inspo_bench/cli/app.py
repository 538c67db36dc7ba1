"""The Typer app, its consoles and progress bars, and `main`: user mistakes become one line and exit code 2."""

from __future__ import annotations

import contextlib
import signal
import sys
import time
from collections.abc import Iterator
from typing import Annotated, Any

import typer
import typer.core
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
from rich.text import Text

from inspo_bench.core.errors import UserError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode="rich", context_settings={"help_option_names": ["-h", "--help"]},
                  help="Benchmark inference-time steering of generative robot policies under constraints.")
# Wide output when piped or captured, so tables written to files are not wrapped at 80 columns. Markup and
# emoji codes are off: what is printed is data (suite names, paths, hosts, stored text), shown as it is.
out = Console(width=None if sys.stdout.isatty() else 220, markup=False, emoji=False, highlight=False)
err = Console(stderr=True, markup=False, emoji=False, highlight=False)
DEBUG = {"on": False}  # --debug: an unexpected error shows its traceback instead of one line

# Exit codes (README, "Exit codes"): every episode done; bad input; some episode failed or the run stopped.
EXIT_OK, EXIT_BAD_INPUT, EXIT_INCOMPLETE = 0, 2, 3

DbOption = Annotated[str | None, typer.Option("--db", help="SQLAlchemy URL (default $INSPO_DB, else "
                                                            "sqlite:///$INSPO_HOME/inspo.db; INSPO_HOME "
                                                            "defaults to results).")]
DeviceOption = Annotated[str, typer.Option("--device", help="cpu | cuda | cuda:N: where the policy, rollout model, "
                                                            "cost and steerer compute; the simulator stays on the "
                                                            "CPU (docs/latency.md).")]


_display_type = typer.core.TyperOption.display_type_rich


def _flag_display_type(self: typer.core.TyperOption, ctx: Any) -> str | None:
    """A flag takes no value, so its help shows no type (typer 0.29 prints '<bool>' after every flag)."""
    return None if self.is_flag else _display_type(self, ctx)


typer.core.TyperOption.display_type_rich = _flag_display_type  # type: ignore[method-assign]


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
    return LoggedProgress(TextColumn("{task.description}", style="bold", markup=False), BarColumn(),
                          MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                          TextColumn("{task.fields[info]}", markup=False), console=err, transient=False)


def print_table(title: str, header: list[str], body: list[list[str]]) -> None:
    table = Table(title=title)
    for col in header:
        table.add_column(col)
    for row in body:
        table.add_row(*row)
    out.print(table)


ARGV: list[str] = []  # the arguments of this invocation, recorded in checkpoint cards


def main(argv: list[str] | None = None) -> int:
    """Run the CLI: user mistakes become one line on stderr and exit code 2; an unexpected error too (naming
    the command), with its traceback only under --debug."""
    ARGV[:] = sys.argv[1:] if argv is None else argv
    DEBUG["on"] = False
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
        return _unexpected(exc)
    if code == 130:  # typer turns Ctrl-C into exit code 130 and returns it
        return _interrupted()
    return code if isinstance(code, int) else EXIT_OK


def _unexpected(exc: Exception) -> int:
    if DEBUG["on"]:
        err.print_exception()
        return EXIT_BAD_INPUT
    command = " ".join(ARGV)[:200]
    return _fail(f"unexpected {type(exc).__name__} in `inspo-bench {command}`: {exc} "
                 "(rerun with --debug for the traceback)")


def version_text() -> str:
    import inspo_bench

    return f"inspo-bench {inspo_bench.__version__}"


def _print_version(value: bool) -> None:
    if value:
        out.print(version_text())
        raise typer.Exit(EXIT_OK)


@app.callback()
def _global_options(
    debug: Annotated[bool, typer.Option("--debug", help="Show the traceback of an unexpected error.")] = False,
    version: Annotated[bool, typer.Option("--version", help="Print the version and exit.", is_eager=True,
                                          callback=_print_version)] = False,
) -> None:
    """Benchmark inference-time steering of generative robot policies under constraints."""
    DEBUG["on"] = debug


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
    return EXIT_INCOMPLETE


def _fail(message: str) -> int:
    line = message.strip().splitlines()[0] if message.strip() else "failed"
    err.print(Text.assemble(("error:", "red"), " ", line), soft_wrap=True)
    return EXIT_BAD_INPUT


def entry() -> None:
    sys.exit(main())
