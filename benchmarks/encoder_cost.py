"""What an image encoder costs here: why the shipped image policies do not use a ResNet-18.

    python benchmarks/encoder_cost.py [--threads 2] [--reps 5] [--side 96 --crop 84]

For each candidate encoder (vision.ImageEncoder at several widths and depths, ResNet-18's among them)
prints its parameters, one training pass (forward + backward + AdamW step) over the frames of one
batch (64 observations x T_o 2 = 128 frames), and one encoding of a planning call's 2 frames, in ms,
medians over --reps, all measured in this one run.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from inspo_bench.policies.vision import RESNET18, EncoderConfig, ImageEncoder

CANDIDATES = {
    "16-64 x1": {"widths": (16, 32, 64), "blocks": (1, 1, 1)},
    "32-128 x1 (shipped)": {"widths": (32, 64, 128), "blocks": (1, 1, 1)},
    "32-128 x2": {"widths": (32, 64, 128), "blocks": (2, 2, 2)},
    "ResNet-18 (64-512 x2)": RESNET18,
}


def timed(fn: object, reps: int) -> float:
    times = []
    for _ in range(reps):
        tic = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(1e3 * (time.perf_counter() - tic))
    return statistics.median(times)


def measure(encoder: ImageEncoder, batch: torch.Tensor, reps: int) -> tuple[float, float]:
    """(one training pass over `batch`, one encoding of 2 frames) in ms."""
    optim = torch.optim.AdamW(encoder.parameters())

    def train_pass() -> None:
        encoder(batch).square().mean().backward()
        optim.step()
        optim.zero_grad(set_to_none=True)

    train_pass()  # warm-up
    train_ms = timed(train_pass, reps)
    encoder.eval()
    with torch.no_grad():
        encoder(batch[:2])
        encode_ms = timed(lambda: encoder(batch[:2]), 4 * reps)
    return train_ms, encode_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--side", type=int, default=96)
    parser.add_argument("--crop", type=int, default=84)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    batch = torch.randint(0, 256, (128, args.side, args.side, 3), dtype=torch.uint8)
    print(f"{args.side} px frames, {args.crop} px crops, {args.threads} torch threads")
    print(f"{'encoder':24} {'params':>10} {'train 128 frames ms':>20} {'encode 2 frames ms':>19}")
    for name, shape in CANDIDATES.items():
        encoder = ImageEncoder(EncoderConfig(args.crop, **shape))
        train_ms, encode_ms = measure(encoder, batch, args.reps)
        params = sum(p.numel() for p in encoder.parameters())
        print(f"{name:24} {params:>10,} {train_ms:>20.0f} {encode_ms:>19.1f}")


if __name__ == "__main__":
    main()
