"""Does a Lift policy still offer a way round the sphere once it holds the block? Mode coverage at the lift.

    python benchmarks/lift_modes.py [--policy drifting|diffusion] [--trials 4,5] [--samples 128] [--plans 2]
    python benchmarks/lift_modes.py --demos [--policy drifting|diffusion] [--samples 64]
    python benchmarks/lift_modes.py --demos --checkpoint results/probe.pt  (a checkpoint of --policy's kind)

Plays each trial nominally (no sphere, no steering) with the shipped policy; at the first --plans
planning calls after the grasp it draws --samples noises and sorts the chunks they give by the rollout
model's prediction: drifting (the eef moves more than 2 cm along x within the 16 steps, as the
drifting demonstrations do) or straight, and feasible (every point 5 cm, radius plus margin, from the
trial's sphere) or not. Half the demonstrations drift; a policy that draws almost no drifting chunk
leaves best-of-N nothing to pick and INSPO only the gradient to find one.

With --demos it asks the same at the demonstrations' own lift starts (10 steps after the gripper first
closes): per group of demonstrations (straight, drifting +x, drifting -x), the summed x commands of the
demonstrated chunk beside the policy's, mean and spread over --samples noises.
"""

from __future__ import annotations

import argparse
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from inspo_bench.core.registry import policy_kind, steerer_class
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import load_suite
from inspo_bench.engine.episode import play_episode
from inspo_bench.policies.shipped import shipped
from inspo_bench.store.scenestore import frozen_scenes
from inspo_bench.tasks.arm.obstacle import SphereKeepOut
from inspo_bench.tasks.lift.expert import GRASP_STEPS, Style
from inspo_bench.tasks.lift.task import POINTS, LiftTask
from inspo_bench.training.train import dataset_path

DRIFT_M = 0.02


class ModeCount:
    """An episode observer that sorts the policy's chunks at the first planning calls after the grasp."""

    def __init__(self, task: LiftTask, scene: Scene, samples: int, plans: int, margin: float) -> None:
        self.task, self.scene, self.samples, self.plans, self.margin = task, scene, samples, plans, margin
        centre = torch.as_tensor(task.sphere_centre(scene), dtype=torch.float32)
        self.keep_out = SphereKeepOut(centre.expand(task.horizon, 3), task.radius, POINTS)  # the suite's, on
        self.seen = 0

    def planned(self, ctx: Any, plan: Any) -> None:
        if not self.task.sim.grasped() or self.seen >= self.plans:
            return
        self.seen += 1
        policy = ctx.policy
        noise = torch.randn((self.samples, *policy.noise_shape), generator=torch.Generator().manual_seed(self.seen))
        with torch.no_grad():
            features = self.task.predictor()(policy.sample(ctx.cond.expand(self.samples, -1), noise))
        feasible = self.keep_out.violation(features, self.margin).amax(dim=(1, 2)) <= 0
        drift = (features[:, -1, 0, 0] - features[:, 0, 0, 0]).abs() > DRIFT_M
        print(f"trial {self.scene.index:2d}  step {self.task.t:3d}  eef z {self.task.sim.eef_pos[2]:.3f} m  "
              f"drifting {int(drift.sum()):3d}/{self.samples} (feasible {int((drift & feasible).sum()):3d})  "
              f"straight {int((~drift).sum()):3d} (feasible {int((~drift & feasible).sum()):3d})", flush=True)

    def stepped(self, env_step: int, outcome: Any) -> None:
        pass


def demo_lift_starts(policy: Any, samples: int) -> None:
    with np.load(dataset_path("lift")) as data:
        side = data["style"][:, [f.name for f in fields(Style)].index("side")]
        obs, actions, ends = data["obs"], data["action"], data["episode_ends"]
    start, rows = 0, []
    noise = torch.randn((samples, *policy.noise_shape), generator=torch.Generator().manual_seed(0))
    for end in ends:
        lift = start + int(np.argmax(actions[start:end, 6] > 0)) + GRASP_STEPS + 1
        with torch.no_grad():
            cond = policy.encode({"state": torch.as_tensor(obs[lift - 1:lift + 1][None], dtype=torch.float32)})
            chunks = policy.sample(cond.expand(samples, -1), noise)  # (samples, steps from now, 7)
        steps = min(chunks.shape[1], end - lift)  # compared over the same steps, within the demonstration
        summed = chunks[:, :steps, 0].sum(dim=1).numpy()
        rows.append((float(actions[lift:lift + steps, 0].sum()), float(summed.mean()), float(summed.std())))
        start = end
    table = np.array(rows)
    for name, chosen in (("straight", side == 0), ("drifting +x", side > 0), ("drifting -x", side < 0)):
        demo, mean, spread = table[chosen].mean(axis=0)
        print(f"{name:12s} {int(chosen.sum()):2d} demos  summed x commands: demonstrated {demo:+.2f}  "
              f"policy {mean:+.2f} (spread over noises {spread:.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", default="drifting", choices=("drifting", "diffusion"))
    parser.add_argument("--trials", default="4,5", help="comma list of lift50 trial indices")
    parser.add_argument("--samples", type=int, default=128)
    parser.add_argument("--plans", type=int, default=2)
    parser.add_argument("--demos", action="store_true", help="ask at the demonstrations' own lift starts")
    parser.add_argument("--checkpoint", default="", help="a checkpoint of --policy's kind instead of the shipped one")
    args = parser.parse_args()
    suite = load_suite("lift50")
    try:
        trials = [int(v) for v in args.trials.split(",")]
    except ValueError:
        parser.error(f"--trials takes a comma list of integers, got '{args.trials}'")
    if any(not 0 <= t < suite.n_scenes for t in trials) or args.samples < 1 or args.plans < 1:
        parser.error(f"--trials must lie in 0..{suite.n_scenes - 1}, --samples and --plans >= 1")
    torch.set_num_threads(1)
    policy = policy_kind(args.policy).load(Path(args.checkpoint)) if args.checkpoint else shipped(suite, args.policy)
    if args.demos:
        demo_lift_starts(policy, args.samples)
        return
    task = suite.make_task()
    assert isinstance(task, LiftTask)
    scenes, _ = frozen_scenes(suite, suite.n_scenes)
    for index in trials:
        observer = ModeCount(task, scenes[index], args.samples, args.plans, suite.plan_margin)
        play_episode(task, policy, steerer_class("none")(), scenes[index], suite, nominal=True, observer=observer)


if __name__ == "__main__":
    main()
