"""Loading an implementation by its import path, `module:attr`: how the registry and task packages find code."""

from __future__ import annotations

import importlib
from typing import Any


def load_object(path: str) -> Any:
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)
