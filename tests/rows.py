"""Comparing result rows across processes: exact for counts and flags, to round-off for floats.

Separate processes can differ in the last bits of a float (oneDNN picks kernels by memory alignment),
which moves a score by ~1e-15; anything beyond 1e-9 relative is a real difference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def assert_rows_equal(a: Sequence[tuple], b: Sequence[tuple]) -> None:
    assert len(a) == len(b), (a, b)
    for row_a, row_b in zip(a, b, strict=True):
        assert len(row_a) == len(row_b), (row_a, row_b)
        for x, y in zip(row_a, row_b, strict=True):
            if isinstance(x, float) or isinstance(y, float):
                assert math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-9), (row_a, row_b)
            else:
                assert x == y, (row_a, row_b)
