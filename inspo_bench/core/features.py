"""Observation features: what a task observes, named and typed, so policies can say what they need.

A task declares its observation as a tuple of `Feature`s and returns one array per feature at every
step; the runner keeps the last T_o of each. Images stay uint8 HWC here; a policy scales them itself.
A checkpoint records the features it was trained on, so loading it against a different suite is refused.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from inspo_bench.core.errors import UserError

KINDS = ("state", "image", "language")
DTYPES = {"state": "float32", "image": "uint8", "language": "str"}

Observation = dict[str, Any]  # feature name -> np.ndarray (state, image) or str (language)
ObsHistory = dict[str, Any]  # feature name -> tensor (B, T_o, *shape), or list of strings for language


@dataclass(frozen=True)
class Feature:
    name: str
    kind: str  # state | image | language
    shape: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise UserError(f"feature '{self.name}': kind must be one of {', '.join(KINDS)}, got '{self.kind}'")

    @property
    def dtype(self) -> str:
        return DTYPES[self.kind]

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "shape": list(self.shape)}

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> Feature:
        return Feature(str(data["name"]), str(data["kind"]), tuple(int(v) for v in data["shape"]))


def describe(features: Sequence[Feature]) -> str:
    return ", ".join(f"{f.name}:{f.kind}{list(f.shape)}" for f in features) or "none"


def check_observation(features: Sequence[Feature], obs: Observation) -> None:
    """Raise ValueError unless `obs` holds exactly the declared features with their shapes and dtypes."""
    names = [f.name for f in features]
    if sorted(obs) != sorted(names):
        raise ValueError(f"observation has features {sorted(obs)}, declared {sorted(names)}")
    for feature in features:
        value = obs[feature.name]
        if feature.kind == "language":
            if not isinstance(value, str):
                raise ValueError(f"feature '{feature.name}' must be a str, got {type(value).__name__}")
            continue
        array = np.asarray(value)
        if array.shape != feature.shape or array.dtype != np.dtype(feature.dtype):
            raise ValueError(f"feature '{feature.name}' is {array.dtype}{list(array.shape)}, declared "
                             f"{feature.dtype}{list(feature.shape)}")


def stack_history(features: Sequence[Feature], history: Sequence[Observation]) -> ObsHistory:
    """T_o observations (oldest first) -> one batch of size 1: tensors (1, T_o, *shape) per feature."""
    stacked: ObsHistory = {}
    for feature in features:
        values = [obs[feature.name] for obs in history]
        if feature.kind == "language":
            stacked[feature.name] = [values[-1]]
        else:
            dtype = torch.uint8 if feature.kind == "image" else torch.float32
            stacked[feature.name] = torch.as_tensor(np.stack(values), dtype=dtype)[None]
    return stacked
