"""Which black bowl a policy reaches for under a given instruction: the check that a LIBERO-Spatial policy
reads the words (tests/test_libero.py, benchmarks/libero_instruction_swap.py)."""

from __future__ import annotations

import numpy as np
import torch

from inspo_bench.core.features import stack_history
from inspo_bench.core.policy import GenerativePolicy
from inspo_bench.core.scene import Scene
from inspo_bench.tasks.libero_spatial.sim import BOWL, CLOSE, GRIPPER, NARROW, OTHER_BOWL
from inspo_bench.tasks.libero_spatial.task import LiberoSpatialTask

CLOSED = (NARROW + CLOSE) / 2  # a gripper target past this snaps to the closing level (sim.gripper_command)


def reach(task: LiberoSpatialTask, policy: GenerativePolicy, scene: Scene, instruction: str, plans: int = 14,
          execute: int = 5) -> tuple[float, float]:
    """(xy distance of the grip site to the target bowl, to the other bowl) when the policy first commands the
    gripper closed, or after `plans` plans of which the first `execute` actions run. The scene's own
    observations with `instruction` in place of its own; constraints off; the noise seeded with 0."""
    task.reset(scene, constraints_on=False)
    generator = torch.Generator().manual_seed(0)
    for _ in range(plans):
        obs = {**task.observation(), "instruction": instruction}
        with torch.no_grad():
            noise = torch.randn((1, *policy.noise_shape), generator=generator)
            chunk = policy.sample(policy.encode(stack_history(task.features, [obs])), noise)[0].numpy()
        for action in chunk[:execute]:
            task.step(action)
            if action[GRIPPER] > CLOSED:
                return _distances(task)
    return _distances(task)


def _distances(task: LiberoSpatialTask) -> tuple[float, float]:
    eef = task.sim.eef_pos[:2]
    target, other = (float(np.linalg.norm(eef - task.sim.pos(name)[:2])) for name in (BOWL, OTHER_BOWL))
    return target, other
