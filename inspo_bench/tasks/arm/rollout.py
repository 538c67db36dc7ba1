"""A differentiable model of the end effector's response to a chunk of OSC_POSE delta actions.

OSC_POSE sets each step's goal to the current pose plus 0.05 m (0.5 rad) per unit action, and the arm
covers only part of it within a step, so a cumulative sum of the deltas overshoots several-fold. The
model here is first order in the per-step displacement d: d_{t+1} = alpha * scale * a_t + beta * d_t,
p_{t+1} = p_t + d_{t+1}, with (alpha, beta) fitted by least squares on demonstration data (`fit`),
separately for position and rotation. It is linear, so a whole chunk is one matmul, batched and
differentiable; `prediction_error` reports its error over chunks of the demonstrations.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from inspo_bench.store.demos import episode_bounds
from inspo_bench.tasks.arm.sim import POS_SCALE, ROT_SCALE

DATA_DIR = Path(__file__).resolve().parents[2] / "data"


def coefficients_file(task: str) -> Path:
    return DATA_DIR / f"{task}_rollout.json"


@dataclass(frozen=True)
class Coefficients:
    pos_alpha: float
    pos_beta: float
    rot_alpha: float
    rot_beta: float


def _ar_fit(displacement: np.ndarray, actions: np.ndarray, ends: np.ndarray, scale: float) -> tuple[float, float]:
    """Least squares for d_{t+1} = alpha * scale * a_t + beta * d_t, pooled over axes and episodes."""
    rows, targets = [], []
    start = 0
    for end in ends:
        d, a = displacement[start:end], actions[start:end]
        rows.append(np.stack([scale * a[1:-1].ravel(), d[:-2].ravel()], axis=1))
        targets.append(d[1:-1].ravel())  # d[t] = position[t+1] - position[t], caused by a[t]
        start = end
    (alpha, beta), *_ = np.linalg.lstsq(np.concatenate(rows), np.concatenate(targets), rcond=None)
    return float(alpha), float(beta)


def rotate(vectors: torch.Tensor, rotvec: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula, batched and differentiable: `vectors` (..., 3) turned by `rotvec` (..., 3); exact
    at any angle, so a fingertip's offset follows a 45-degree wrist turn, and smooth through no turn
    (written with sinc, whose gradient is defined at 0)."""
    angle = torch.linalg.vector_norm(rotvec, dim=-1, keepdim=True)
    vectors = vectors.expand_as(rotvec)
    along = (rotvec * vectors).sum(dim=-1, keepdim=True)
    return (vectors * torch.cos(angle) + torch.linalg.cross(rotvec, vectors) * torch.sinc(angle / torch.pi)
            + rotvec * along * 0.5 * torch.sinc(angle / (2 * torch.pi)) ** 2)


def rotation_steps(before_xyzw: np.ndarray, after_xyzw: np.ndarray) -> np.ndarray:
    """Rotation vectors (world frame) taking each `before` orientation to its `after` one."""
    return (Rotation.from_quat(after_xyzw) * Rotation.from_quat(before_xyzw).inv()).as_rotvec()


def displacements(obs: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-step eef position and rotation (rotation vector) displacements, 0 at each episode's last step."""
    pos, rot = np.zeros((len(obs), 3)), np.zeros((len(obs), 3))
    start = 0
    for end in ends:
        p = obs[start:end, 0:3].astype(np.float64)
        q = obs[start:end, 3:7].astype(np.float64)
        pos[start:end - 1] = p[1:] - p[:-1]
        rot[start:end - 1] = rotation_steps(q[:-1], q[1:])
        start = end
    return pos, rot


def episodes(dataset: Path, keep: slice = slice(None)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kept episodes `keep` of a demonstration dataset: observations, actions and their end indices."""
    with np.load(dataset) as data:
        obs, actions, ends = data["obs"], data["action"], data["episode_ends"]
    pieces = [slice(int(a), int(b)) for a, b in episode_bounds(ends)[keep]]
    return (np.concatenate([obs[p] for p in pieces]), np.concatenate([actions[p] for p in pieces]),
            np.cumsum([p.stop - p.start for p in pieces]))


def fit(dataset: Path, keep: slice = slice(None)) -> Coefficients:
    obs, actions, ends = episodes(dataset, keep)
    pos, rot = displacements(obs, ends)
    return Coefficients(*_ar_fit(pos, actions[:, 0:3], ends, POS_SCALE),
                        *_ar_fit(rot, actions[:, 3:6], ends, ROT_SCALE))


def save(coeffs: Coefficients, errors: dict[str, float], path: Path) -> None:
    path.write_text(json.dumps({"coefficients": asdict(coeffs), "chunk_error": errors}, indent=1) + "\n")


def load(task: str) -> Coefficients:
    return Coefficients(**json.loads(coefficients_file(task).read_text())["coefficients"])


def _response(alpha: float, beta: float, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of p_{t+1} - p_0 (t < horizon) on d_0 and on each scaled action a_0..a_{T-1}."""
    on_d0, on_a = np.zeros(horizon), np.zeros((horizon, horizon))
    d_d0, d_a = 1.0, np.zeros(horizon)
    cum_d0, cum_a = 0.0, np.zeros(horizon)
    for t in range(horizon):
        d_d0 = beta * d_d0
        d_a = beta * d_a
        d_a[t] += alpha
        cum_d0, cum_a = cum_d0 + d_d0, cum_a + d_a
        on_d0[t], on_a[t] = cum_d0, cum_a
    return on_d0, on_a


class EefRollout:
    """offsets(d0 (..., 3), actions (..., T, 3)) -> displacement from now after each step (..., T, 3)."""

    def __init__(self, alpha: float, beta: float, scale: float, horizon: int) -> None:
        on_d0, on_a = _response(alpha, beta, horizon)
        self.on_d0 = torch.as_tensor(on_d0, dtype=torch.float32)
        self.on_a = torch.as_tensor(on_a * scale, dtype=torch.float32)

    def __call__(self, d0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        horizon = actions.shape[-2]  # .to(actions): the chunk's dtype and device
        return (self.on_d0[:horizon, None].to(actions) * d0.to(actions)[..., None, :]
                + torch.einsum("ts,...sd->...td", self.on_a[:horizon, :horizon].to(actions), actions))


def prediction_error(dataset: Path, coeffs: Coefficients, horizon: int = 16,
                     keep: slice = slice(None)) -> dict[str, float]:
    """Position error (m) of the predicted eef position after `horizon` steps, over demo chunks."""
    obs, actions, ends = episodes(dataset, keep)
    pos, _ = displacements(obs, ends)
    model = EefRollout(coeffs.pos_alpha, coeffs.pos_beta, POS_SCALE, horizon)
    errors, start = [], 0
    for end in ends:
        for t in range(start + 1, end - horizon, 4):
            d0 = torch.as_tensor(pos[t - 1], dtype=torch.float32)
            chunk = torch.as_tensor(actions[t:t + horizon, 0:3], dtype=torch.float32)
            predicted = model(d0, chunk)[-1].numpy()
            errors.append(float(np.linalg.norm(obs[t + horizon, 0:3] - obs[t, 0:3] - predicted)))
        start = end
    e = np.array(errors)
    return {"chunks": len(e), "horizon": horizon, "mean_m": float(e.mean()), "p95_m": float(np.percentile(e, 95))}


def main() -> None:
    """`python -m inspo_bench.tasks.arm.rollout TASK [DATASET] [--holdout K] [--horizon H]`: fit on the task's
    demonstrations (all but the last K kept episodes), report the error, write data/TASK_rollout.json."""
    import argparse

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("task")
    parser.add_argument("dataset", nargs="?", type=Path, default=None)
    parser.add_argument("--holdout", type=int, default=0, help="kept episodes at the end left out of the fit")
    parser.add_argument("--horizon", type=int, default=16, help="chunk length the error is reported at")
    args = parser.parse_args()
    dataset = args.dataset or DATA_DIR / f"{args.task}_demos.npz"
    fitted = slice(None, -args.holdout) if args.holdout else slice(None)
    coeffs = fit(dataset, fitted)
    errors = prediction_error(dataset, coeffs, args.horizon, fitted)
    naive = prediction_error(dataset, Coefficients(1.0, 0.0, 1.0, 0.0), args.horizon, fitted)  # a plain sum
    errors["cumulative_sum_mean_m"] = naive["mean_m"]
    report = f"{args.horizon}-step end-point error: mean {errors['mean_m'] * 100:.2f} cm, " \
             f"p95 {errors['p95_m'] * 100:.2f} cm over {errors['chunks']} chunks " \
             f"(cumulative sum: mean {naive['mean_m'] * 100:.1f} cm)"
    if args.holdout:
        held = prediction_error(dataset, coeffs, args.horizon, slice(-args.holdout, None))
        errors["heldout"] = {"episodes": args.holdout, **held}
        report += f"; on the {args.holdout} held-out episodes: mean {held['mean_m'] * 100:.2f} cm, " \
                  f"p95 {held['p95_m'] * 100:.2f} cm over {held['chunks']} chunks"
    out = coefficients_file(args.task)
    save(coeffs, errors, out)
    print(f"{coeffs}\n{report} -> {out}")


if __name__ == "__main__":
    main()
