"""Where results and caches go: $INSPO_HOME, else `results/` in the working directory (as always)."""

from __future__ import annotations

import os
from pathlib import Path


def results_dir() -> Path:
    """The database, caches, figures, videos, plots and reports live here unless a flag names another place."""
    return Path(os.environ.get("INSPO_HOME") or "results")
