"""The expert solves Push-T; scenes are deterministic, solvable and have two regions that bite."""

from __future__ import annotations

import json

import numpy as np
import torch

from inspo_bench.core.constraints import total_violation
from inspo_bench.core.spec import load_suite, read_scenes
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


def test_cached_scenes_of_an_older_generator_version_are_generated_again(isolated, monkeypatch) -> None:
    """A task whose generator changed bumps its scene_version: its cached scenes are not reused."""
    from dataclasses import replace

    from inspo_bench.core import registry
    from inspo_bench.store import scenestore
    first = scenestore.generated_scenes("pusht", 4242, 1)
    cache = scenestore.cache_dir() / "pusht-seed4242.json"
    body = json.loads(cache.read_text())
    body["scenes"][0]["seed"] += 1  # what an older generator would have made
    cache.write_text(json.dumps(body))
    assert scenestore.generated_scenes("pusht", 4242, 1)[0].seed == first[0].seed + 1  # same version: reused
    shipped = registry.task_package
    newer = shipped("pusht").scene_version + 1
    monkeypatch.setattr(registry, "task_package", lambda name: replace(shipped(name), scene_version=newer))
    assert scenestore.generated_scenes("pusht", 4242, 1)[0].seed == first[0].seed
    assert json.loads(cache.read_text())["scene_version"] == newer
    body = json.loads(cache.read_text())
    del body["scene_version"]  # a cache written before versions existed is version 1
    body["scenes"][0]["seed"] += 1
    cache.write_text(json.dumps(body))
    assert scenestore.generated_scenes("pusht", 4242, 1)[0].seed == first[0].seed


def test_a_newer_scene_generator_names_another_scene_set(monkeypatch) -> None:
    """Runs on a newer generator's scenes must not resume (or replay) those of an older one."""
    from dataclasses import replace

    from inspo_bench.core import registry
    from inspo_bench.store import scenestore
    assert scenestore.generated_set_id("pusht", 3) == "seed:3:g1"  # version 1: the id runs always had
    shipped = registry.task_package
    monkeypatch.setattr(registry, "task_package", lambda name: replace(shipped(name), scene_version=2))
    assert scenestore.generated_set_id("pusht", 3) == "seed:3:g1:v2"
