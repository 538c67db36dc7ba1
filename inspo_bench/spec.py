"""Frozen descriptions of suites, scenes and runs, loaded and validated from suite files.

An episode is defined by data alone — (suite, scene index, scene seed) — never by worker order,
and a run is identified by a hash of its semantic configuration so that re-running resumes it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from inspo_bench.constraints import Region, region_from_dict
from inspo_bench.errors import UserError

SUITES_DIR = Path(__file__).resolve().parent.parent / "suites"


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


@dataclass(frozen=True)
class Horizons:
    observe: int
    predict: int
    execute: int

    def __post_init__(self) -> None:
        if not (1 <= self.execute <= self.predict) or self.observe < 1:
            raise UserError(f"bad horizons {self}: need observe >= 1 and 1 <= execute <= predict")


@dataclass(frozen=True)
class SuiteSpec:
    name: str
    task: str
    obs: str
    horizons: Horizons
    max_steps: int
    scene_seed: int
    n_scenes: int
    plan_margin: float
    path: Path
    description: str = ""
    scenes_file: Path | None = field(default=None)
    policies: dict[str, str] = field(default_factory=dict)  # policy name -> shipped checkpoint file

    def semantic(self) -> dict[str, Any]:
        """What identifies the suite's episodes (the file path does not)."""
        return {"name": self.name, "task": self.task, "obs": self.obs, "horizons": asdict(self.horizons),
                "max_steps": self.max_steps, "plan_margin": self.plan_margin}


def _require(table: dict[str, Any], key: str, kind: type, where: str) -> Any:
    if key not in table:
        raise UserError(f"{where}: missing key '{key}'")
    value = table[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise UserError(f"{where}: '{key}' must be {kind.__name__}, got {value!r}")
    return value


def _policies(table: Any, where: str) -> dict[str, str]:
    if not isinstance(table, dict) or not all(isinstance(v, str) for v in table.values()):
        raise UserError(f"{where}: [policies] must map policy names to checkpoint file names")
    return dict(table)


def list_suites() -> list[Path]:
    return sorted(SUITES_DIR.glob("*.toml"))


def load_suite(name_or_path: str) -> SuiteSpec:
    """Load a suite by name (suites/NAME.toml) or by path; every defect becomes a UserError."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = SUITES_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        known = ", ".join(p.stem for p in list_suites()) or "none"
        raise UserError(f"unknown suite '{name_or_path}' (known: {known})")
    where = f"suite file {path}"
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{where} is not valid TOML: {exc}") from None
    hz = _require(data, "horizons", dict, where)
    horizons = Horizons(_require(hz, "observe", int, where), _require(hz, "predict", int, where),
                        _require(hz, "execute", int, where))
    scenes_file = data.get("scenes_file")
    suite = SuiteSpec(
        name=_require(data, "name", str, where),
        task=_require(data, "task", str, where),
        obs=_require(data, "obs", str, where),
        horizons=horizons,
        max_steps=_require(data, "max_steps", int, where),
        scene_seed=_require(data, "scene_seed", int, where),
        n_scenes=_require(data, "n_scenes", int, where),
        plan_margin=_require(data, "plan_margin", float, where),
        path=path,
        description=data.get("description", ""),
        scenes_file=(path.parent / scenes_file) if scenes_file else None,
        policies=_policies(data.get("policies", {}), where),
    )
    if suite.max_steps < 1 or suite.n_scenes < 1:
        raise UserError(f"{where}: max_steps and n_scenes must be positive")
    return suite


def read_scenes(path: Path) -> list[Scene]:
    """Scenes from a JSON scene file (as `inspo-bench scenes --format json` writes it)."""
    try:
        data = json.loads(path.read_text())
        entries = data["scenes"]
    except FileNotFoundError:
        raise UserError(f"scene file {path} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise UserError(f"scene file {path} is corrupt: {exc!r}") from None
    scenes = [Scene.from_dict(e) for e in entries]
    if [s.index for s in scenes] != list(range(len(scenes))):
        raise UserError(f"scene file {path} is corrupt: indices must run 0..n-1 in order")
    return scenes


def scenes_json(task: str, scene_seed: int, scenes: list[Scene]) -> str:
    return json.dumps({"task": task, "scene_seed": scene_seed, "scenes": [s.to_dict() for s in scenes]},
                      indent=1)


def config_hash(config: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of a run's semantic configuration."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()
