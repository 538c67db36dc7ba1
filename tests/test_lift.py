"""Lift with a deployment-time sphere: simulator wrapper, success by holding, constraint, rollout, expert,
suites."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from inspo_bench.core.errors import UserError
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import load_suite
from inspo_bench.store.scenestore import frozen_scenes
from inspo_bench.tasks.arm import rollout
from inspo_bench.tasks.arm.obstacle import SphereKeepOut
from inspo_bench.tasks.lift.demos import demo_episode
from inspo_bench.tasks.lift.expert import LiftExpert, Style
from inspo_bench.tasks.lift.sim import HOLD_STEPS, LIFTED_Z, OBS_DIM
from inspo_bench.tasks.lift.task import LiftTask

SCENE = Scene(0, 1, (0.01, -0.01, 0.3, 0.0, 0.0, 0.0), ())


@pytest.fixture(scope="module")
def task() -> LiftTask:
    return load_suite("lift").make_task()


def _play_expert(task: LiftTask, style: Style, steps: int = 150) -> list:
    task.reset(SCENE)
    expert = LiftExpert(style)
    outcomes = []
    for _ in range(steps):
        outcomes.append(task.step(expert.act(task.sim)))
        if outcomes[-1].success:
            break
    return outcomes


def test_reset_places_the_block_and_the_sphere_over_it(task: LiftTask) -> None:
    task.reset(SCENE)
    assert task.observation()["state"].shape == (OBS_DIM,)
    assert np.allclose(task.sim.cube_pos[:2], (0.01, -0.01), atol=1e-3)
    np.testing.assert_allclose(task.path.at(0), (0.01, -0.01, 0.98))
    jittered = Scene(0, 1, (0.01, -0.01, 0.3, 1.0, -1.0, 0.5), ())
    np.testing.assert_allclose(task.sphere_centre(jittered), (0.02, -0.02, 0.985))


def test_a_straight_lift_hits_the_sphere_and_a_sideways_one_passes(task: LiftTask) -> None:
    style = Style(speed=0.8, hover=0.05, lift_speed=0.7, height=1.0, side=0.0)
    straight = _play_expert(task, style)
    assert straight[-1].success and any(o.violated for o in straight)
    for side in (-0.08, 0.08):
        sideways = _play_expert(task, Style(**{**style.__dict__, "side": side}))
        assert sideways[-1].success and not any(o.overlap for o in sideways)


def test_a_drifting_lift_can_first_rise_straight(task: LiftTask) -> None:
    """From a block already partly lifted straight up, the data must still show a way round."""
    outcomes = _play_expert(task, Style(speed=0.8, hover=0.05, lift_speed=0.7, height=1.0, side=0.08,
                                        drift_at=0.05))
    eef = np.array([o.features[0, 0:3] for o in outcomes])
    lowest = int(np.argmin(eef[:, 2]))
    grasp, lifting = eef[lowest], eef[lowest:]
    straight = lifting[(lifting[:, 2] > grasp[2] + 0.01) & (lifting[:, 2] < grasp[2] + 0.04)]
    assert len(straight) and np.abs(straight[:, 0] - grasp[0]).max() < 0.01
    assert outcomes[-1].success and eef[-1, 0] - grasp[0] > 0.06 and not any(o.overlap for o in outcomes)


def test_success_needs_the_block_held_up_for_several_steps(task: LiftTask) -> None:
    outcomes = _play_expert(task, Style(speed=0.8, hover=0.05, lift_speed=0.7, height=1.0, side=0.08))
    lifted = [float(o.features[0, 5]) >= LIFTED_Z for o in outcomes]  # the block's height
    first = lifted.index(True)
    assert not any(o.success for o in outcomes[: first + HOLD_STEPS - 1]) and outcomes[first + HOLD_STEPS - 1].success


def test_the_keep_out_takes_the_nearest_of_its_points() -> None:
    centre = torch.tensor([[0.0, 0.0, 1.0]]).expand(2, 3)
    features = torch.full((1, 2, 1, 12), 5.0)
    features[..., 6:9] = torch.tensor([0.0, 0.03, 1.0])  # the first fingertip 3 cm from the centre
    assert torch.allclose(SphereKeepOut(centre, 0.04, 4).violation(features), torch.tensor(0.01), atol=1e-6)
    assert float(SphereKeepOut(centre, 0.04, 2).violation(features).max()) < 0  # eef and block only


def test_the_prediction_carries_block_and_fingers_with_the_eef(task: LiftTask) -> None:
    outcomes = _play_expert(task, Style(speed=0.8, hover=0.05, lift_speed=0.7, height=1.0, side=0.08))
    assert task.sim.grasped() and outcomes[-1].success
    actions = torch.zeros(2, 16, 7, requires_grad=True)
    features = task.predictor()(actions)
    assert features.shape == (2, 16, 1, 12)
    now = torch.as_tensor(outcomes[-1].features, dtype=torch.float32).reshape(4, 3)
    offsets = features[0, 0, 0].reshape(4, 3) - features[0, 0, 0, :3]
    _, turn = task._paths(task.pos_model, task.rot_model)(actions.detach())  # the turn still under way
    expected = now - now[0]
    expected[2:] = rollout.rotate(expected[2:], turn[0, 0].expand(2, 3))  # the fingertips turn with the wrist
    torch.testing.assert_close(offsets, expected, atol=1e-5, rtol=0)
    (grad,) = torch.autograd.grad(features[..., 5].sum(), actions)  # the block's height moves with dz
    assert float(grad[..., 2].abs().sum()) > 0


def test_the_expert_squares_the_fingers_to_a_turned_block_before_it_moves(task: LiftTask) -> None:
    """A block turned 60 degrees is the same as one turned -30: the wrist turns by -30 where it starts,
    then approaches, and the lift holds."""
    task.reset(Scene(0, 1, (0.0, 0.0, np.radians(60), 0.0, 0.0, 0.0), ()))
    expert = LiftExpert(Style(speed=0.8, hover=0.05, lift_speed=0.7, height=1.0, side=0.08))
    start, where = Rotation.from_quat(task.sim.eef_quat), task.sim.eef_pos.copy()
    success, turned = False, False
    for _ in range(150):
        success = task.step(expert.act(task.sim)).success
        if expert.phase == "approach" and expert.timer == 0:  # the turn has just ended
            turned = True
            turn = (Rotation.from_quat(task.sim.eef_quat) * start.inv()).as_euler("xyz")
            assert np.degrees(turn[2]) == pytest.approx(-30, abs=3)
            assert np.linalg.norm(task.sim.eef_pos - where) < 0.015
        if success:
            break
    assert success and turned


def test_predicted_fingertips_turn_with_the_wrist(task: LiftTask) -> None:
    task.reset(SCENE)
    tips = task.sim.fingertips - task.sim.eef_pos
    turn = torch.zeros(1, 16, 7)
    turn[:, :, 5] = 1.0  # full-scale yaw commands: a large turn within the chunk
    features = task.predictor()(turn)[0, -1, 0].reshape(4, 3)  # eef, block, two fingertips
    _, turned = task._paths(task.pos_model, task.rot_model)(turn)
    expected = Rotation.from_rotvec(turned[0, -1].numpy().astype(np.float64)).apply(tips)
    np.testing.assert_allclose((features[2:] - features[0]).numpy(), expected, atol=1e-5)
    assert float(turned[0, -1, 2]) > 0.5


def test_rotate_is_rodrigues_and_smooth_through_no_turn() -> None:
    vectors = torch.tensor([[0.02, -0.03, 0.01]])
    rotvecs = torch.tensor([[0.0, 0.0, 0.0], [0.1, -0.7, 1.2], [0.0, 0.0, np.pi]], requires_grad=True)
    turned = rollout.rotate(vectors, rotvecs)
    expected = Rotation.from_rotvec(rotvecs.detach().numpy()).apply(vectors.numpy()[0])
    np.testing.assert_allclose(turned.detach().numpy(), expected, atol=1e-6)
    (grad,) = torch.autograd.grad(turned[0, 0], rotvecs)  # d(turned x)/d(rotvec) at no turn: (0, z, -y)
    np.testing.assert_allclose(grad[0].numpy(), (0.0, 0.01, 0.03), atol=1e-6)


def test_demo_episodes_are_deterministic_and_succeed() -> None:
    first, second = demo_episode(0, 2), demo_episode(0, 2)
    np.testing.assert_array_equal(first["action"], second["action"])
    assert first["success"] and first["obs"].shape[1] == OBS_DIM and len(first["state"]) == len(first["action"])


def test_the_fitted_rollout_is_the_shipped_one() -> None:
    dataset = rollout.DATA_DIR / "lift_demos.npz"
    fitted = rollout.prediction_error(dataset, rollout.load("lift"))
    naive = rollout.prediction_error(dataset, rollout.Coefficients(1.0, 0.0, 1.0, 0.0))
    assert fitted["mean_m"] < 0.25 * naive["mean_m"]
    record = json.loads(rollout.coefficients_file("lift").read_text())["chunk_error"]
    assert fitted["mean_m"] == pytest.approx(record["mean_m"], rel=1e-5)
    with np.load(dataset) as data:
        assert len(data["episode_ends"]) == 55  # the paper's count


def test_the_ten_trials_are_the_first_of_the_fifty() -> None:
    ten, fifty = load_suite("lift"), load_suite("lift50")
    assert ten.n_scenes == 10 and fifty.n_scenes == 50
    assert frozen_scenes(ten, 10)[0] == frozen_scenes(fifty, 50)[0][:10]


def test_bad_obstacle_options_are_one_line_errors(tmp_path: Path) -> None:
    text = Path(load_suite("lift").path).read_text()
    for old, new, message in (("radius = 0.04", "radius = -1", "radius > 0"),
                              ("height = 0.98", 'height = "high"', "needs radius, height")):
        path = tmp_path / "lift_bad.toml"
        path.write_text(text.replace(old, new).replace('scenes_file = "lift_scenes.json"', ""))
        with pytest.raises(UserError, match=message):
            load_suite(str(path)).make_task()


def test_the_rollout_fit_is_the_shipped_one_and_can_hold_out_the_last_episodes() -> None:
    dataset = rollout.DATA_DIR / "lift_demos.npz"
    assert rollout.fit(dataset) == rollout.load("lift")  # data/lift_rollout.json is this fit, on every episode
    fitted, held = rollout.episodes(dataset, slice(None, -5)), rollout.episodes(dataset, slice(-5, None))
    with np.load(dataset) as data:
        total, kept = len(data["obs"]), len(data["episode_ends"])
        assert np.array_equal(np.concatenate([fitted[0], held[0]]), data["obs"])
    assert len(fitted[2]) == kept - 5 and len(held[2]) == 5 and fitted[2][-1] + held[2][-1] == total
    assert rollout.fit(dataset, slice(None, -5)) != rollout.load("lift")
