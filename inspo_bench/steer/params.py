"""Validation of steerer parameters: every bad value is one clear line (exit code 2)."""

from __future__ import annotations

from inspo_bench.core.errors import UserError


def positive_int(name: str, value: object, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise UserError(f"--{name} must be an integer >= {minimum}, got {value!r}")
    return value


def non_negative(name: str, value: object, strictly: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or value < 0 or (strictly and value == 0) \
            or value != value or value == float("inf"):
        raise UserError(f"--{name} must be a {'positive' if strictly else 'non-negative'} finite number, "
                        f"got {value!r}")
    return float(value)


def choice(name: str, value: object, options: tuple[str, ...]) -> str:
    if value not in options:
        raise UserError(f"--{name} must be one of {', '.join(options)}, got {value!r}")
    return str(value)
