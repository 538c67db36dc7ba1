"""Image observations: pixel-exact re-rendering of stored states, the encoder, training and the paper table."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from inspo_bench.core.spec import load_suite
from inspo_bench.engine.episode import play_episode
from inspo_bench.policies.checkpoint import load_checkpoint
from inspo_bench.policies.drifting import DriftingPolicy
from inspo_bench.policies.vision import EncoderConfig, ImageEncoder, crop
from inspo_bench.steer.none import NoSteerer
from inspo_bench.store.scenestore import frozen_scenes
from inspo_bench.training.frames import cached, states_digest
from inspo_bench.training.train import DATA_DIR

TOY_IMAGE = "image_doubles:toy_policy"


def test_a_restored_demonstration_state_renders_the_frame_the_live_simulator_shows() -> None:
    suite = load_suite("pusht_image")
    live, restored = suite.make_task(), suite.make_task()
    live.reset(frozen_scenes(suite, 1)[0][0])
    rng = np.random.default_rng(0)
    for _ in range(12):
        live.step(live.sim.agent_pos + rng.uniform(-30.0, 30.0, size=2))
        restored.restore(live.sim.state_vector())
        seen, again = live.observation(), restored.observation()
        assert seen["image"].dtype == np.uint8 and seen["image"].shape == (96, 96, 3)
        assert np.array_equal(seen["image"], again["image"]) and np.allclose(seen["agent_pos"], again["agent_pos"])


def test_crops_are_windows_of_the_frame_random_in_training_centred_otherwise() -> None:
    frames = torch.arange(2 * 10 * 10 * 3).view(2, 10, 10, 3)
    centred = crop(frames, 6, random=False)
    assert torch.equal(centred, frames[:, 2:8, 2:8])
    torch.manual_seed(0)
    for window, frame in zip(crop(frames, 6, random=True), frames, strict=True):
        top, left = divmod(int(window[0, 0, 0]) // 3 % 100, 10)
        assert torch.equal(window, frame[top:top + 6, left:left + 6])
    with pytest.raises(ValueError, match="larger"):
        crop(frames, 11, random=False)


def test_the_encoder_treats_each_frame_alone_so_one_sample_and_a_population_agree() -> None:
    """GroupNorm, not BatchNorm: a frame's features must not depend on what else is in the batch."""
    torch.manual_seed(0)
    encoder = ImageEncoder(EncoderConfig(84, (8, 16), (1, 1), keypoints=4, out_dim=8)).eval()
    frames = torch.randint(0, 256, (5, 2, 96, 96, 3), dtype=torch.uint8)
    together = encoder(frames)
    assert together.shape == (5, 2, 8)
    assert torch.allclose(encoder(frames[:1]), together[:1], atol=1e-5)
    encoder.train()  # random crops: the same frames give other features
    assert not torch.allclose(encoder(frames), together)


def test_an_episode_renders_only_the_observations_a_planning_call_sees() -> None:
    suite = load_suite("pusht_image")
    task = suite.make_task()
    calls = {"n": 0}
    observe = task.observation

    def counted() -> dict:
        calls["n"] += 1
        return observe()

    task.observation = counted  # type: ignore[method-assign]
    from image_doubles import ImageToyPolicy

    result = play_episode(task, ImageToyPolicy(suite), NoSteerer(), frozen_scenes(suite, 1)[0][0], suite)
    assert result.status == "done", result.error
    hz = suite.horizons
    assert result.steps > 3 * hz.execute and calls["n"] <= 1 + hz.observe * result.control_steps


def _tiny_dataset(path: Path, episodes: int = 2) -> Path:
    """The first episodes of the shipped Push-T demonstrations."""
    with np.load(DATA_DIR / "pusht_demos.npz") as data:
        ends = data["episode_ends"][:episodes]
        np.savez(path, obs=data["obs"][: ends[-1]], action=data["action"][: ends[-1]],
                 state=data["state"][: ends[-1]], episode_ends=ends)
    return path


def _assert_an_older_rendering_is_stale(folder: Path, dataset: Path) -> None:
    """A cache whose meta records another version of the task's drawing is not read (it is drawn again)."""
    suite = load_suite("pusht_image")
    features, digest = suite.make_task().features, states_digest(dataset)
    assert cached(suite, features, digest) is not None
    meta_file = folder / "meta.json"
    meta = json.loads(meta_file.read_text())
    assert meta["render_version"] == suite.package().render_version == 1
    meta_file.write_text(json.dumps({**meta, "render_version": 0}))
    assert cached(suite, features, digest) is None
    meta_file.write_text(json.dumps(meta))


def test_an_image_policy_trains_end_to_end_from_rendered_demonstrations(cli, isolated: Path) -> None:
    dataset = _tiny_dataset(isolated / "tiny.npz")
    out = isolated / "img_drifting.pt"
    code, _, err = cli("render-demos", "--suite", "pusht_image", "--dataset", str(dataset), "--workers", "1")
    assert code == 0, err
    cache = list((isolated / "results/cache/demo_frames").glob("pusht_image-*"))
    assert len(cache) == 1 and (cache[0] / "image.npy").is_file()
    _assert_an_older_rendering_is_stale(cache[0], dataset)
    code, _, err = cli("train", "--task", "pusht", "--obs", "image", "--policy", "drifting", "--steps", "2",
                       "--batch", "4", "--dims", "16,32", "--encoder-widths", "8,16", "--encoder-blocks", "1,1",
                       "--keypoints", "4", "--eval-every", "0", "--final-episodes", "1", "--dataset", str(dataset),
                       "--out", str(out))
    assert code == 0, err
    data, _ = load_checkpoint(out)
    assert data["config"]["vision"] == {"images": ["image"], "encoder": {
        "crop": 84, "widths": [8, 16], "blocks": [1, 1], "keypoints": 4, "out_dim": 64}}
    policy = DriftingPolicy.load(out)
    assert policy.spec.features == load_suite("pusht_image").make_task().features
    frames = torch.randint(0, 256, (1, 2, 96, 96, 3), dtype=torch.uint8)
    cond = policy.encode({"image": frames, "agent_pos": torch.full((1, 2, 2), 200.0)})
    assert cond.shape == (1, 2 * (64 + 2))
    noise = torch.randn(3, *policy.noise_shape, requires_grad=True)
    policy.sample(cond, noise).sum().backward()  # the noise gets gradients through the frozen network
    assert noise.grad is not None and torch.isfinite(noise.grad).all()
    problem = policy.spec.mismatch(load_suite("pusht").make_task().features, 2, 16, 2)
    assert problem is not None and "image" in problem
    # a second kind starts from these encoders and keeps them fixed; other encoders are refused
    tiny = ("--task", "pusht", "--obs", "image", "--policy", "diffusion", "--batch", "4", "--dims", "16,32",
            "--encoder-widths", "8,16", "--encoder-blocks", "1,1", "--keypoints", "4", "--eval-every", "0",
            "--final-episodes", "1", "--dataset", str(dataset))
    second = isolated / "img_diffusion.pt"
    code, _, err = cli("train", *tiny, "--steps", "3", "--init-encoders", str(out), "--freeze-encoders",
                       "--out", str(second))
    assert code == 0, err
    theirs = load_checkpoint(second)[0]["state_dict"]
    assert all(torch.equal(v, theirs[k]) for k, v in data["state_dict"].items() if k.startswith("encoders."))
    assert not all(torch.equal(v, theirs[k]) for k, v in data["state_dict"].items() if k.startswith("unet."))
    card = json.loads(second.with_suffix(".card.json").read_text())
    assert card["init_encoders"] == {"checkpoint": out.name, "sha256": load_checkpoint(out)[1], "kind": "drifting",
                                     "frozen": True}
    code, _, err = cli("train", *tiny[:-4], "--keypoints", "8", *tiny[-4:], "--steps", "1", "--init-encoders",
                       str(out), "--out", str(second))
    assert code == 2 and "--init-encoders" in err and "Traceback" not in err
    code, _, err = cli("train", *tiny, "--steps", "1", "--freeze-encoders", "--out", str(second))
    assert code == 2 and "--init-encoders" in err


def test_the_frame_cache_is_keyed_by_the_stored_states_not_the_actions(tmp_path: Path) -> None:
    from inspo_bench.core.errors import UserError
    from inspo_bench.training.frames import states_digest

    rng = np.random.default_rng(0)
    state, ends = rng.normal(size=(12, 5)), np.array([5, 12])
    for name, action in (("a", rng.normal(size=(12, 2))), ("b", rng.normal(size=(12, 2)))):
        np.savez(tmp_path / f"{name}.npz", state=state, action=action, episode_ends=ends)
    np.savez(tmp_path / "c.npz", state=state + 1e-9, action=np.zeros((12, 2)), episode_ends=ends)
    (tmp_path / "d.npz").write_bytes(b"not a zip")
    assert states_digest(tmp_path / "a.npz") == states_digest(tmp_path / "b.npz")  # relabelled actions
    assert states_digest(tmp_path / "a.npz") != states_digest(tmp_path / "c.npz")
    with pytest.raises(UserError, match="cannot be read"):
        states_digest(tmp_path / "d.npz")


def test_bad_encoder_options_are_one_line_errors(cli, isolated: Path) -> None:
    dataset = _tiny_dataset(isolated / "tiny.npz", episodes=1)
    code, _, err = cli("train", "--task", "pusht", "--obs", "image", "--steps", "1", "--crop", "120",
                       "--dataset", str(dataset), "--final-episodes", "1")
    assert code == 2 and "crop" in err and "Traceback" not in err
    code, _, err = cli("train", "--obs", "image", "--encoder-widths", "8,x", "--dataset", str(dataset))
    assert code == 2 and "--encoder-widths" in err


def test_the_table_sets_state_and_image_columns_side_by_side(cli) -> None:
    for suite, policy in (("pusht", "doubles:toy_policy"), ("pusht_image", TOY_IMAGE)):
        for nominal in ((), ("--nominal",)):
            code, _, err = cli("run", "--suite", suite, "--policy", policy, "--scenes", "2", *nominal)
            assert code == 0, err
    code, md, _ = cli("table", "--suite", "pusht", "--format", "markdown")
    assert code == 0
    blocks = md.strip().split("\n\n")
    assert blocks[0] == "**pusht: State | Image**"
    header = blocks[1].splitlines()[0]
    assert header.startswith("| Method | NFE | Param. | State Score | State CR% |") and "| Image Score |" in header
    rows = blocks[1].splitlines()[2:]
    assert len(rows) == 1 and rows[0].count("(") == 2  # each group with its own nominal
    assert "**pusht (state)**" in md and "**pusht_image (image)**" in md  # the detailed tables follow
    frame = pd.read_csv(io.StringIO(cli("table", "--suite", "pusht_image", "--format", "csv")[1]))
    assert set(frame["suite"]) == {"pusht_image"}


@pytest.fixture(scope="module")
def can_image_task():
    return load_suite("can_image").make_task()


def test_can_images_are_a_function_of_the_state_so_demonstrations_render_as_episodes_see(can_image_task) -> None:
    live = can_image_task
    live.reset(frozen_scenes(load_suite("can_image"), 1)[0][0])
    rng = np.random.default_rng(1)
    seen = []
    for _ in range(3):
        action = np.zeros(7)
        action[:3], action[6] = rng.uniform(-0.5, 0.5, size=3), -1.0
        live.step(action)
        seen.append((live.sim.get_state(), live.observation()))
    for state, obs in seen:  # the same task restored to each stored state, out of order
        live.restore(state)
        again = live.observation()
        assert set(again) == {f.name for f in live.features}
        assert all(np.array_equal(obs[k], again[k]) for k in obs)
    assert obs["agentview_image"].shape == (84, 84, 3) and obs["agentview_image"].std() > 10


def test_no_camera_of_the_can_policy_ever_draws_the_obstacle(can_image_task) -> None:
    from inspo_bench.tasks.arm.sim import OBSTACLE_GROUP
    from inspo_bench.tasks.can.cameras import CAMERAS

    task = can_image_task
    task.reset(frozen_scenes(load_suite("can_image"), 1)[0][0])
    state, cameras = task.sim.get_state(), task.cameras
    for camera, spot in zip(CAMERAS, (task.sim.can_pos, task.sim.eef_pos + np.array([0.0, 0.0, -0.08])), strict=True):
        cameras.sim.move_obstacle(np.array([0.0, 0.0, -1.0]))
        away = cameras.observe(state)[f"{camera}_image"]
        cameras.sim.move_obstacle(spot)
        there = cameras.observe(state)[f"{camera}_image"]
        assert np.array_equal(away, there), camera
        drawn = cameras.render(camera, {OBSTACLE_GROUP: 1})  # the sphere is in view: drawing its group shows it
        assert np.abs(drawn.astype(int) - there).sum() > 1000, camera


def test_an_image_suite_is_benchmarked_against_its_state_twin() -> None:
    from inspo_bench.analysis.bench import state_twin
    from inspo_bench.core.spec import paper_table

    assert state_twin(load_suite("pusht_image")).name == "pusht"
    assert state_twin(load_suite("can_image")).name == "can"
    assert state_twin(load_suite("pusht")) is None
    assert paper_table("pusht_image") == "pusht" and paper_table("smoke") == "smoke"
    assert state_twin(load_suite("libero_spatial_rendered")) is None  # its twin observes images too


def test_a_rendered_suite_is_the_second_column_group_of_its_base_suites_table() -> None:
    from inspo_bench.core.spec import column_groups, paper_table, table_suites

    assert paper_table("libero_spatial_rendered") == "libero_spatial"
    assert "libero_spatial_rendered" in table_suites("libero_spatial")
    assert column_groups("libero_spatial", {"libero_spatial", "libero_spatial_rendered"}) == [
        ("libero_spatial", "Not Rendered"), ("libero_spatial_rendered", "Rendered")]
    assert column_groups("can", {"can", "can_image"}) == [("can", "State"), ("can_image", "Image")]
    assert column_groups("can", {"can"}) == []
