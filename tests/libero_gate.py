"""Whether the LIBERO tests run: without the [libero] extra they skip with the line that says how to install
it; with INSPO_REQUIRE_LIBERO=1 (as `.ci/run` sets once the extra is installed) they fail instead."""

from __future__ import annotations

import os

import pytest

from inspo_bench.tasks.libero_spatial import libero as libero_env

REQUIRED = os.environ.get("INSPO_REQUIRE_LIBERO") == "1"
if REQUIRED and not libero_env.available():
    raise RuntimeError(f"INSPO_REQUIRE_LIBERO=1 but {libero_env.INSTALL_HINT}")
needs_libero = pytest.mark.skipif(not libero_env.available(), reason=libero_env.INSTALL_HINT)
