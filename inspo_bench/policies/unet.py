"""What the checkpointed policy kinds share: a ConditionalUnet1D, min/max normalizers and a spec.

A kind (Drifting, Diffusion Policy, ...) subclasses `UnetPolicy` and adds its sampler, its training
loss and its `TrainOptions`; loading, saving, encoding and the spec check live here once.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature, ObsHistory
from inspo_bench.core.policy import PolicySpec
from inspo_bench.policies.checkpoint import build_net, load_checkpoint, load_net, save_checkpoint
from inspo_bench.policies.normalize import MinMax


@dataclass(frozen=True)
class NoOptions:
    """A kind with no training options of its own."""


def spec_of(data: dict[str, Any]) -> PolicySpec:
    """The checkpoint's spec; checkpoints written before specs were recorded observe one state vector."""
    if "spec" in data:
        return PolicySpec.from_dict(data["spec"])
    cfg = data["config"]
    return PolicySpec((Feature("state", "state", (int(cfg["obs_dim"]),)),), int(cfg["observe"]),
                      int(cfg["predict"]), int(cfg["action_dim"]))


def _latest(texts: Any) -> list[str]:
    """A batch's instructions: a list (one per sample) at run time, or training rows (B, T_o): the last."""
    array = np.asarray(texts)
    return [str(t) for t in (array[:, -1] if array.ndim == 2 else array)]


class UnetPolicy:
    """Base of the U-Net policy kinds: observation history -> FiLM condition; normalized chunks <-> world."""

    kind: ClassVar[str]
    TrainOptions: ClassVar[type] = NoOptions
    nfe: int

    def __init__(self, net: torch.nn.Module, obs_norm: MinMax, act_norm: MinMax, spec: PolicySpec,
                 digest: str, net_config: dict[str, Any]) -> None:
        for kind, modules in (("image", "encoders"), ("language", "instructions")):
            missing = [f.name for f in spec.features if f.kind == kind and f.name not in getattr(net, modules, {})]
            if missing:
                raise UserError(f"policy kind '{self.kind}': the network has no {kind} encoder for {missing}")
        self.net, self.obs_norm, self.act_norm, self.spec, self.digest = net, obs_norm, act_norm, spec, digest
        self.net_config = net_config
        self.name = self.kind
        self.observe = spec.observe

    @property
    def chunk_shape(self) -> tuple[int, int]:
        return (self.spec.predict, self.spec.action_dim)

    def encode(self, obs: ObsHistory, encoded: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """Each step's image features (one encoder per camera), then its normalized state features,
        over the T_o history, flattened, then each instruction's embedding once: (B, T_o * D + E).
        `encoded` holds cameras' encoder outputs (B, T_o, out_dim) already known, used in place of their
        frames (training on frozen encoders)."""
        known = encoded or {}
        parts = [known[f.name] if f.name in known else self.net.encoders[f.name](obs[f.name])
                 for f in self.spec.features if f.kind == "image"]
        states = [obs[f.name] for f in self.spec.features if f.kind == "state"]
        if states:
            parts.append(self.obs_norm.normalize(torch.cat(states, dim=-1)))
        texts = [self.net.instructions[f.name](_latest(obs[f.name])) for f in self.spec.features
                 if f.kind == "language"]
        return torch.cat([torch.cat(parts, dim=-1).flatten(1), *texts], dim=-1)

    def to(self, device: torch.device) -> UnetPolicy:
        """This policy, its network and normalizers moved to `device` (in place)."""
        self.net.to(device)
        self.obs_norm, self.act_norm = self.obs_norm.to(device), self.act_norm.to(device)
        return self

    def expand(self, cond: torch.Tensor, batch: int) -> torch.Tensor:
        return cond.expand(batch, -1) if len(cond) == 1 else cond

    def to_world(self, chunk: torch.Tensor) -> torch.Tensor:
        """Normalized full chunk -> world-unit actions from the current step on (chunk index T_o - 1)."""
        return self.act_norm.unnormalize(chunk)[:, self.observe - 1:]

    def loss(self, cond: torch.Tensor, target: torch.Tensor, options: Any) -> torch.Tensor:
        """Training loss for conditions (B, C) and normalized demonstrated chunks (B, T_p, A)."""
        raise NotImplementedError

    @classmethod
    def load(cls, path: Path, **options: Any) -> UnetPolicy:
        data, digest = load_checkpoint(path)
        if data["kind"] != cls.kind:
            raise UserError(f"checkpoint {path} holds a '{data['kind']}' policy, not '{cls.kind}'")
        return cls(load_net(data, path), MinMax.from_state(data["obs_norm"]), MinMax.from_state(data["act_norm"]),
                   spec_of(data), digest, data["config"], **options)

    def save(self, path: Path, net: torch.nn.Module | None = None) -> str:
        """Write this policy (or `net`'s weights in its place, e.g. the EMA copy) as a checkpoint; its sha256."""
        return save_checkpoint(path, self.kind, self.net_config, net or self.net, self.obs_norm, self.act_norm,
                               self.spec.to_dict())

    def with_net(self, net: torch.nn.Module) -> UnetPolicy:
        """The same policy around other weights (training evaluates its EMA copy this way)."""
        return type(self)(net, self.obs_norm, self.act_norm, self.spec, "training", self.net_config)

    @classmethod
    def untrained(cls, spec: PolicySpec, net_cfg: dict[str, Any], obs_norm: MinMax, act_norm: MinMax) -> UnetPolicy:
        """A fresh network for training (its digest says so)."""
        return cls(build_net(net_cfg), obs_norm, act_norm, spec, "training", net_cfg)
