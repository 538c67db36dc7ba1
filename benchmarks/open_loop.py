"""How well a policy fits its own training windows, before any closed-loop trial.

    python benchmarks/open_loop.py CHECKPOINT --suite libero_spatial_state --dataset DEMOS.npz
        [--kind drifting] [--frame-every 1] [--windows 256]

Samples one chunk per training window (seeded noise) and prints the mean absolute error per action
dimension against the demonstrated chunk, beside two references: another window's demonstrated chunk
(what a policy that ignores its observation scores) and the dataset's mean chunk. A policy that is no
closer than another window has learned nothing of the observation, whatever its loss says.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from inspo_bench.core import registry
from inspo_bench.core.policy import PolicySpec
from inspo_bench.core.spec import load_suite
from inspo_bench.training.train import load_windows, observation_frames, on_rendered_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--suite", required=True, help="The suite the policy observes as (its training suite).")
    parser.add_argument("--dataset", type=Path, required=True)
    parser.add_argument("--kind", default="drifting")
    parser.add_argument("--frame-every", type=int, default=1)
    parser.add_argument("--windows", type=int, default=256)
    args = parser.parse_args()
    torch.set_num_threads(1)
    suite = load_suite(args.suite)
    hz = suite.horizons
    windows = load_windows(args.dataset, hz.observe, hz.predict)
    spec = PolicySpec(suite.make_task().features, hz.observe, hz.predict, windows.actions.shape[-1])
    frames = observation_frames(suite, spec, args.dataset, windows, args.frame_every)
    windows = on_rendered_rows(windows, args.dataset, args.frame_every)
    policy = registry.policy_kind(args.kind).load(args.checkpoint)
    picked = torch.as_tensor(np.random.default_rng(0).choice(len(windows.actions), args.windows, replace=False))
    rows = windows.index[picked]
    obs = {k: v[rows] if torch.is_tensor(v) else v[rows.numpy()] for k, v in frames.items()}
    demo = windows.actions[picked][:, hz.observe - 1:]
    with torch.no_grad():
        noise = torch.randn((len(picked), *policy.noise_shape), generator=torch.Generator().manual_seed(0))
        chunk = policy.sample(policy.encode(obs), noise)
    other = demo[torch.randperm(len(picked), generator=torch.Generator().manual_seed(1))]
    for label, guess in (("policy", chunk), ("another window", other), ("mean chunk", demo.mean(0, keepdim=True))):
        error = (guess - demo).abs().mean(dim=(0, 1)).numpy()
        print(f"{label:>15}: " + " ".join(f"{e:.3f}" for e in error))


if __name__ == "__main__":
    main()
