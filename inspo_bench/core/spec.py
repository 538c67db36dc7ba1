"""Frozen descriptions of suites, scenes and runs, loaded and validated from suite files.

An episode is defined by data alone — (suite, scene index, scene seed) — never by worker order,
and a run is identified by a hash of its semantic configuration so that re-running resumes it.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from inspo_bench.core.errors import UserError
from inspo_bench.core.scene import Scene

if TYPE_CHECKING:
    from inspo_bench.core.task import Task, TaskPackage

SUITES_DIR = Path(__file__).resolve().parent.parent.parent / "suites"


@dataclass(frozen=True)
class Horizons:
    observe: int
    predict: int
    execute: int

    def __post_init__(self) -> None:
        if not (1 <= self.execute <= self.predict) or self.observe < 1:
            raise UserError(f"'horizons' need observe >= 1 and 1 <= execute <= predict, got observe={self.observe}, "
                            f"predict={self.predict}, execute={self.execute}")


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
    options: dict[str, Any] = field(default_factory=dict)  # task constructor keywords ([options])
    # What one unit of constraint violation is in the task's own length unit (Push-T: 1 px; Can: 2 mm), so
    # that hinge weights such as --lambda-c mean the same on every task.
    violation_unit: float = 1.0
    # Per-steerer parameter defaults tuned for this suite ([steerers.NAME]); flags given on the command line
    # win. Not part of `semantic`: the steerer's resolved parameters already identify its runs.
    steerer_defaults: dict[str, dict[str, Any]] = field(default_factory=dict)

    def semantic(self) -> dict[str, Any]:
        """What identifies the suite's episodes (the file path does not)."""
        semantic = {"name": self.name, "task": self.task, "obs": self.obs, "horizons": asdict(self.horizons),
                    "max_steps": self.max_steps, "plan_margin": self.plan_margin}
        if self.options:  # only when present, so suites without options keep their run hashes
            semantic["options"] = self.options
        if self.violation_unit != 1.0:
            semantic["violation_unit"] = self.violation_unit
        return semantic

    def package(self) -> TaskPackage:
        from inspo_bench.core import registry

        return registry.task_package(self.task)

    def make_task(self) -> Task:
        """The suite's task object (one simulator), built from its [options]."""
        try:
            return self.package().task_class()(self.obs, self.horizons.predict, **self.options)
        except TypeError as exc:
            raise UserError(f"suite '{self.name}': bad [options] for task '{self.task}': {exc}") from None


# The suite-file schema: key -> (type, required). Nested tables are dicts of the same form.
HORIZONS_SCHEMA: dict[str, tuple[type, bool]] = {"observe": (int, True), "predict": (int, True),
                                                 "execute": (int, True)}
SUITE_SCHEMA: dict[str, tuple[Any, bool]] = {
    "name": (str, True), "task": (str, True), "obs": (str, True), "description": (str, False),
    "max_steps": (int, True), "scene_seed": (int, True), "n_scenes": (int, True), "plan_margin": (float, True),
    "scenes_file": (str, False), "horizons": (HORIZONS_SCHEMA, True), "policies": (dict, False),
    "violation_unit": (float, False),
    "options": (dict, False),  # task-specific settings, passed to the task's constructor (which checks them)
    "steerers": (dict, False),  # [steerers.NAME] tables: that steerer's defaults on this suite
}


def validate_table(table: dict[str, Any], schema: dict[str, tuple[Any, bool]], where: str,
                   prefix: str = "") -> dict[str, Any]:
    """Check types, required and unknown keys; every message names the field (e.g. 'horizons.execute')."""
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise UserError(f"{where}: unknown key '{prefix}{unknown[0]}' (known: {', '.join(sorted(schema))})")
    clean: dict[str, Any] = {}
    for key, (kind, required) in schema.items():
        field_name = prefix + key
        if key not in table:
            if required:
                raise UserError(f"{where}: missing key '{field_name}'")
            continue
        value = table[key]
        if isinstance(kind, dict):
            if not isinstance(value, dict):
                raise UserError(f"{where}: '{field_name}' must be a table, got {value!r}")
            clean[key] = validate_table(value, kind, where, f"{field_name}.")
            continue
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise UserError(f"{where}: '{field_name}' must be {kind.__name__}, got {value!r}")
        clean[key] = value
    return clean


def _steerer_defaults(table: dict[str, Any], where: str) -> dict[str, dict[str, Any]]:
    from inspo_bench.core import registry

    if not all(isinstance(v, dict) for v in table.values()):
        raise UserError(f"{where}: 'steerers' must hold one table per steerer (steerers.inspo, ...)")
    unknown = sorted(set(table) - set(registry.STEERERS))
    if unknown:
        raise UserError(f"{where}: unknown steerer '{unknown[0]}' under 'steerers' "
                        f"(known: {', '.join(registry.STEERERS)})")
    return {name: dict(values) for name, values in table.items()}


def _policies(table: dict[str, Any], where: str) -> dict[str, str]:
    if not all(isinstance(v, str) for v in table.values()):
        raise UserError(f"{where}: 'policies' must map policy names to checkpoint file names")
    return dict(table)


# A paper table's two column groups: the twin suite's name suffix, the base suite's label and the twin's
# (`pusht` | `pusht_image`: State | Image; `libero_spatial` | `libero_spatial_rendered`: Not Rendered | Rendered).
COLUMN_GROUPS = (("image", "State", "Image"), ("rendered", "Not Rendered", "Rendered"))


def table_suites(suite: str) -> list[str]:
    """The suites one paper table covers: `pusht` is the State columns and `pusht_image` the Image ones."""
    return [suite, *(f"{suite}_{suffix}" for suffix, _, _ in COLUMN_GROUPS)]


def paper_table(suite: str) -> str:
    """The paper table a suite's rows belong to: its name without a column-group suffix (`pusht_image` -> `pusht`)."""
    for suffix, _, _ in COLUMN_GROUPS:
        if suite.endswith(f"_{suffix}"):
            return suite[: -len(suffix) - 1]
    return suite


def column_groups(table: str, suites: set[str]) -> list[tuple[str, str]]:
    """(suite, label) of the paper table's two column groups, in the paper's order; [] unless both have rows."""
    for suffix, base, twin in COLUMN_GROUPS:
        if table in suites and f"{table}_{suffix}" in suites:
            return [(table, base), (f"{table}_{suffix}", twin)]
    return []


def list_suites() -> list[Path]:
    return sorted(SUITES_DIR.glob("*.toml"))


def load_suite(name_or_path: str) -> SuiteSpec:
    """Load a suite by name (suites/NAME.toml) or by path; every defect becomes a UserError."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = SUITES_DIR / f"{name_or_path}.toml"
    shown = name_or_path if len(name_or_path) <= 80 else name_or_path[:77] + "..."
    try:
        found = path.is_file()
    except (OSError, ValueError):  # a name too long for a path, or with a NUL byte
        found = False
    if not found:
        known = ", ".join(p.stem for p in list_suites()) or "none"
        raise UserError(f"unknown suite '{shown}' (known: {known})")
    where = f"suite file {path}"
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{where} is not valid TOML: {exc}") from None
    except OSError as exc:
        raise UserError(f"cannot read {where}: {exc.strerror or exc}") from None
    data = validate_table(data, SUITE_SCHEMA, where)
    try:
        horizons = Horizons(**data["horizons"])
    except UserError as exc:
        raise UserError(f"{where}: {exc}") from None
    suite = SuiteSpec(
        name=data["name"], task=data["task"], obs=data["obs"], horizons=horizons,
        max_steps=data["max_steps"], scene_seed=data["scene_seed"], n_scenes=data["n_scenes"],
        plan_margin=data["plan_margin"], path=path, description=data.get("description", ""),
        scenes_file=(path.parent / data["scenes_file"]) if data.get("scenes_file") else None,
        policies=_policies(data.get("policies", {}), where),
        options=data.get("options", {}),
        violation_unit=data.get("violation_unit", 1.0),
        steerer_defaults=_steerer_defaults(data.get("steerers", {}), where),
    )
    if suite.max_steps < 1 or suite.n_scenes < 1:
        raise UserError(f"{where}: 'max_steps' and 'n_scenes' must be positive")
    if not math.isfinite(suite.violation_unit) or suite.violation_unit <= 0:
        raise UserError(f"{where}: 'violation_unit' must be a finite number > 0, got {suite.violation_unit}")
    if not math.isfinite(suite.plan_margin) or suite.plan_margin < 0:
        raise UserError(f"{where}: 'plan_margin' must be a finite number >= 0, got {suite.plan_margin}")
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
