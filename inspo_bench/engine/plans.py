"""Experiment plans: a TOML file listing runs (or grids of runs), so a table is one file a user can copy.

    suite = "pusht"                  # top-level keys: defaults for every [[run]] below
    [[run]]
    steerer = "none"
    policy = ["drifting", "diffusion"]   # a list sweeps, as a comma list does on the command line
    nominal = [true, false]

Keys are the `run` command's (`suite`, `steerer`, `policy`, `n_scenes`, `scene_seed`, `nominal`, `nfe`,
`fast`, `device`); any other key is a steerer parameter. Lists expand in the order written, the first key
varying slowest, so a plan plays its runs in the order a shell loop over the same flags would.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from inspo_bench.core.errors import UserError

KEY_TYPES: dict[str, tuple[type, ...]] = {
    "suite": (str,), "steerer": (str,), "policy": (str,), "n_scenes": (int,), "scene_seed": (int,),
    "nominal": (bool,), "nfe": (int,), "fast": (bool,), "device": (str,),
}


@dataclass(frozen=True)
class RunSpec:
    """One run as the command line or a plan names it (everything but where and how many workers play it)."""

    suite: str
    steerer: str = "none"
    params: dict[str, Any] = field(default_factory=dict)
    policy: str | None = None
    n_scenes: int | None = None
    scene_seed: int | None = None
    nominal: bool = False
    nfe: int | None = None
    fast: bool = False
    device: str = "cpu"

    @property
    def label(self) -> str:
        """What tells the runs of one sweep apart in progress lines."""
        parts = [f"{k}={v}" for k, v in self.params.items()]
        parts += [f"policy={self.policy}"] if self.policy else []
        parts += [f"nfe={self.nfe}"] if self.nfe is not None else []
        parts += ["nominal"] if self.nominal else []
        return ", ".join(parts)


def read_plan(path: Path) -> list[RunSpec]:
    """The plan's runs in order; a missing file, bad TOML, an unknown shape or a wrongly typed key is one line."""
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise UserError(f"cannot read plan {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"plan {path} is not valid TOML: {str(exc).splitlines()[0]}") from None
    entries = data.pop("run", None)
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise UserError(f"plan {path} has no [[run]] entries")
    specs = [spec for i, entry in enumerate(entries) for spec in _expand(path, i, {**data, **entry})]
    return specs


def _expand(path: Path, index: int, entry: dict[str, Any]) -> list[RunSpec]:
    where = f"plan {path}, run {index + 1}"
    if "suite" not in entry:
        raise UserError(f"{where}: no suite (set it in the entry or at the top of the file)")
    choices = []
    for key, value in entry.items():
        values = value if isinstance(value, list) else [value]
        if not values:
            raise UserError(f"{where}: '{key}' is an empty list")
        for v in values:
            _check(where, key, v)
        choices.append([(key, v) for v in values])
    return [_spec(dict(combo)) for combo in itertools.product(*choices)]


def _check(where: str, key: str, value: Any) -> None:
    allowed = KEY_TYPES.get(key, (int, float, str, bool))
    ok = isinstance(value, allowed) and (bool in allowed or not isinstance(value, bool))
    if not ok:
        kind = " or ".join(t.__name__ for t in allowed)
        raise UserError(f"{where}: '{key}' must be {kind}, not {value!r}"[:300])


def _spec(values: dict[str, Any]) -> RunSpec:
    known = {k: values.pop(k) for k in list(values) if k in KEY_TYPES}
    return RunSpec(params=values, **known)
