"""A scene: one evaluation episode's world, and the stable seeds scenes are derived from."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

from inspo_bench.core.constraints import Region, region_from_dict
from inspo_bench.core.errors import UserError


def derive_seed(*parts: int | str) -> int:
    """A stable 32-bit seed from any tuple of ints and strings (independent of numpy versions)."""
    digest = hashlib.sha256(json.dumps(parts).encode()).digest()
    return int.from_bytes(digest[:4], "little")


@dataclass(frozen=True)
class Scene:
    """One evaluation episode's world: start state, obstacle regions and the episode's noise seed."""

    index: int
    seed: int
    init_state: tuple[float, ...]
    regions: tuple[Region, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "seed": self.seed, "init_state": list(self.init_state),
                "regions": [r.to_dict() for r in self.regions]}

    @staticmethod
    def from_dict(data: dict[str, Any]) -> Scene:
        try:
            return Scene(int(data["index"]), int(data["seed"]),
                         tuple(float(v) for v in data["init_state"]),
                         tuple(region_from_dict(r) for r in data["regions"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"bad scene entry: {exc!r}") from None
