"""Steerer parameters as one dataclass per steerer: validation, help text, table column and run identity.

A field is declared with `param(default, help, check, column=...)`. The `run` command's flags and
comma-list sweeps, the table's Param. column and the run's identity are all derived from these
declarations, so a new parameter is one line in its steerer's config.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import Field, asdict, dataclass, field, fields
from typing import Any, ClassVar

from inspo_bench.core.errors import UserError

Check = Callable[[str, Any], Any]  # (flag name, value) -> the validated value, or a UserError


def param(default: Any, help: str, check: Check, column: str | None = None) -> Any:
    """A steerer parameter; `column` names it in the table's Param. column (None: not shown there)."""
    return field(default=default, metadata={"help": help, "check": check, "column": column})


def flag_name(name: str) -> str:
    return name.replace("_", "-")


@dataclass(frozen=True)
class SteererConfig:
    """Base of every steerer's config: validates each field with its declared check."""

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, f.metadata["check"](flag_name(f.name), vars(self)[f.name]))

    @classmethod
    def build(cls, steerer: str, params: Mapping[str, Any]) -> SteererConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise UserError(f"steerer '{steerer}' has no parameter '{unknown[0]}' "
                            f"(its parameters: {', '.join(sorted(known)) or 'none'})")
        return cls(**params)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def declared(config_cls: type[SteererConfig]) -> list[Field[Any]]:
    return list(fields(config_cls))


class ConfiguredSteerer:
    """Base of the shipped steerers: a config, a table label and order, and a version for run identity.

    Bump `version` when a change alters what the same parameters plan, so old runs are not resumed."""

    name: ClassVar[str]
    label: ClassVar[str]  # the table's Method column
    order: ClassVar[int] = 9  # position among the table's rows
    version: ClassVar[int] = 1
    fast_version: ClassVar[int] = 1  # bump when `accelerate` changes what --fast plans (worker.fast_identity)
    default_policy: ClassVar[str] = "drifting"
    population: ClassVar[str | None] = None  # the parameter counting the chunks it samples per call (np, n)
    Config: ClassVar[type[SteererConfig]]
    # Parameters added after runs were first stored, each with the value that plans as the steerer did
    # before it existed: a stored run that lacks one had that value (whatever today's default is).
    introduced: ClassVar[dict[str, Any]] = {}

    def __init__(self, **params: Any) -> None:
        self.config = self.Config.build(self.name, params)
        self.reset()

    def params(self) -> dict[str, Any]:
        """Every parameter, defaults included: they identify the run."""
        return self.config.as_dict()

    def accelerate(self) -> None:
        """--fast: compile what the steerer runs beyond the policy's network (most steerers: nothing)."""

    def reset(self) -> None:
        """Forget per-episode state (e.g. a warm-start population)."""
