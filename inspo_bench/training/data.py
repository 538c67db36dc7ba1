"""Training windows from a demonstration dataset, in Diffusion Policy's convention.

Sample t of an episode: observations t-T_o+1 .. t (the first repeated at the episode start; kept as
dataset rows, so per-step features such as images are gathered only for a batch) and actions
t-T_o+1 .. t-T_o+T_p (the last repeated at the episode end). The action executed at time t is therefore
chunk index T_o - 1.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.store.demos import episode_bounds


@dataclass
class Windows:
    index: torch.Tensor  # (N, T_o) dataset rows of each window's observations
    actions: torch.Tensor  # (N, T_p, A)
    obs: torch.Tensor  # (F, D) the stored per-step state observations, one row per dataset step
    digest: str  # sha256 of the dataset file
    episodes: int
    episode: torch.Tensor  # (N,) the episode each window belongs to


def load_windows(path: Path, observe: int, predict: int) -> Windows:
    try:
        raw = path.read_bytes()
        with np.load(path) as data:
            obs, actions, ends = data["obs"], data["action"], data["episode_ends"]
    except FileNotFoundError:
        raise UserError(f"dataset {path} does not exist (make it with `inspo-bench demos`)") from None
    except (OSError, ValueError, KeyError) as exc:
        raise UserError(f"dataset {path} is unreadable: {exc}") from None
    obs_windows, act_windows, episode = [], [], []
    for start, end in episode_bounds(ends):
        length = end - start
        t = np.arange(length)
        obs_windows.append(np.clip(t[:, None] + np.arange(-observe + 1, 1)[None], 0, length - 1) + start)
        act_idx = np.clip(t[:, None] + np.arange(-observe + 1, predict - observe + 1)[None], 0, length - 1) + start
        act_windows.append(actions[act_idx])
        episode.append(np.full(length, len(episode)))
    return Windows(torch.as_tensor(np.concatenate(obs_windows), dtype=torch.long),
                   torch.as_tensor(np.concatenate(act_windows), dtype=torch.float32),
                   torch.as_tensor(obs, dtype=torch.float32), hashlib.sha256(raw).hexdigest(), len(ends),
                   torch.as_tensor(np.concatenate(episode), dtype=torch.long))
