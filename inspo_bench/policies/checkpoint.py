"""Checkpoints: EMA weights, normalizers and the config that rebuilds the policy, loaded weights-only."""

from __future__ import annotations

import hashlib
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from inspo_bench.core.errors import UserError
from inspo_bench.policies.nets import ConditionalUnet1D
from inspo_bench.policies.normalize import MinMax

CHECKPOINT_DIR = Path(__file__).resolve().parent.parent / "checkpoints"


def save_checkpoint(path: Path, kind: str, config: dict[str, Any], net: torch.nn.Module,
                    obs_norm: MinMax, act_norm: MinMax, spec: dict[str, Any]) -> str:
    """Write atomically; returns the file's sha256. `spec` is the policy's PolicySpec as a dict."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"kind": kind, "config": config, "state_dict": {k: v.detach().cpu().clone() for k, v in
                                                               net.state_dict().items()},
                "obs_norm": obs_norm.state(), "act_norm": act_norm.state(), "spec": spec}, tmp)
    tmp.replace(path)
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_checkpoint(path: Path) -> tuple[dict[str, Any], str]:
    """The checkpoint's contents and sha256; a missing or corrupt file is a one-line UserError."""
    try:
        raw = path.read_bytes()
        data = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise UserError(f"checkpoint {path} does not exist") from None
    except (RuntimeError, pickle.UnpicklingError, zipfile.BadZipFile, EOFError, ValueError, OSError) as exc:
        raise UserError(f"checkpoint {path} is corrupt or not a checkpoint: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict) or not {"kind", "config", "state_dict", "obs_norm", "act_norm"} <= data.keys():
        raise UserError(f"checkpoint {path} is not an inspo-bench policy checkpoint")
    return data, hashlib.sha256(raw).hexdigest()


def build_net(config: dict[str, Any]) -> torch.nn.Module:
    """The U-Net alone for a state policy; with `vision` or `language` in the config, the U-Net and its image
    and instruction encoders (an instruction enters the condition once, not per observed step)."""
    from inspo_bench.policies.language import InstructionEncoder
    from inspo_bench.policies.vision import EncoderConfig, ImageEncoder, VisionUnet

    vision = config.get("vision") or {}
    language = config.get("language") or {}
    encoder = EncoderConfig.from_dict(vision["encoder"]) if vision else None
    images = list(vision.get("images", ()))
    texts = list(language.get("features", ()))
    per_step = config["obs_dim"] + len(images) * (encoder.out_dim if encoder else 0)
    cond_dim = per_step * config["observe"] + len(texts) * int(language.get("dim", 0))
    unet = ConditionalUnet1D(config["action_dim"], cond_dim, tuple(config["down_dims"]),
                             config.get("step_embed_dim", 64))
    if not (images or texts):
        return unet
    return VisionUnet(unet, {name: ImageEncoder(encoder) for name in images} if encoder else {},
                      {name: InstructionEncoder(language["vocab"], int(language["dim"])) for name in texts})


def load_net(data: dict[str, Any], path: Path) -> torch.nn.Module:
    net = build_net(data["config"])
    try:
        net.load_state_dict(data["state_dict"])
    except (RuntimeError, KeyError) as exc:
        raise UserError(f"checkpoint {path} does not fit its own config: {str(exc).splitlines()[0]}") from None
    net.eval()
    net.requires_grad_(False)  # frozen: steering differentiates through it, never into it
    return net
