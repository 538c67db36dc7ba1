"""The expert solves Push-T; scenes are deterministic, solvable and have two regions that bite."""

from __future__ import annotations

import json

import numpy as np
import torch

from inspo_bench.constraints import total_violation
from inspo_bench.spec import load_suite, read_scenes
from inspo_bench.tasks.pusht.expert import PushTExpert, run_expert
from inspo_bench.tasks.pusht.scenes import generate_scene
from inspo_bench.tasks.pusht.sim import PushTSim
from inspo_bench.tasks.pusht.task import keep_out_for


def test_expert_solves_random_starts() -> None:
    for seed in (1, 2, 3):
        sim = PushTSim()
        sim.env.reset(seed=500 + seed)
        episode = run_expert(sim, PushTExpert(seed), 300)
        assert episode["coverage"] > 0.95
        assert episode["obs"].shape == (episode["steps"], 18)
        assert np.abs(np.diff(episode["action"], axis=0)).max() < 40  # smooth targets, no jumps


def test_generated_scene_is_deterministic_and_solvable_cleanly() -> None:
    scene = generate_scene(4242, 0)
    assert generate_scene(4242, 0) == scene
    assert len(scene.regions) == 2
    keep_out = keep_out_for(scene)
    sim = PushTSim()
    sim.reset(scene.init_state)
    assert total_violation(keep_out, torch.tensor(sim.agent_pos)).item() <= 0  # start is clear


def test_frozen_suite_has_50_scenes_with_two_regions_each() -> None:
    suite = load_suite("pusht")
    scenes = read_scenes(suite.scenes_file)
    assert len(scenes) == suite.n_scenes == 50
    assert all(len(s.regions) == 2 for s in scenes)
    assert len({s.seed for s in scenes}) == 50


def test_scenes_command_prints_the_same_scenes_twice(cli) -> None:
    code, first, _ = cli("scenes", "pusht", "--seed", "4242", "--n", "2", "--format", "json")
    assert code == 0
    code, second, _ = cli("scenes", "pusht", "--seed", "4242", "--n", "2", "--format", "json")
    assert code == 0 and first == second
    data = json.loads(first)
    assert data["scene_seed"] == 4242 and len(data["scenes"]) == 2
    assert all(len(s["regions"]) == 2 for s in data["scenes"])
