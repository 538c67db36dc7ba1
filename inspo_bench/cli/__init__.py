"""The `inspo-bench` command line: thin commands that parse, validate and call library functions."""

from inspo_bench.cli import data, listing, pictures, report, run  # noqa: F401  (registers the commands)
from inspo_bench.cli.app import app, entry, main

__all__ = ["app", "entry", "main"]
