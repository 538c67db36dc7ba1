"""Can pick-and-place: simulator wrapper, moving obstacle, constraints, rollout model, expert, suite."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from inspo_bench.core.errors import UserError
from inspo_bench.core.scene import Scene
from inspo_bench.core.spec import load_suite
from inspo_bench.core.steerer import PlanContext
from inspo_bench.report.planning import BACKUP_KINDS
from inspo_bench.steer.inspo import EVADE, PARTICLE, UNVERIFIED, InspoSteerer
from inspo_bench.tasks.arm import rollout
from inspo_bench.tasks.arm.obstacle import ObstaclePath, SphereKeepOut
from inspo_bench.tasks.arm.reach import ReachLimit, shoulder_of
from inspo_bench.tasks.can.demos import demo_episode
from inspo_bench.tasks.can.expert import GOAL_XY, CanExpert, Style, run_expert
from inspo_bench.tasks.can.scenes import MAX_STEPS, NO_OBSTACLE, shared_sim
from inspo_bench.tasks.can.sim import OBS_DIM
from inspo_bench.tasks.can.task import LIFTED_Z, CanTask, UprightLimit

SCENE = Scene(0, 1, (0.1, -0.25, 0.4), ())


@pytest.fixture(scope="module")
def task() -> CanTask:
    return load_suite("can").make_task()


def test_reset_places_the_can_and_observes_23_numbers(task: CanTask) -> None:
    task.reset(SCENE)
    assert task.observation()["state"].shape == (OBS_DIM,)
    assert np.allclose(task.sim.can_pos[:2], (0.1, -0.25), atol=1e-3)
    assert task.tilt() < math.radians(1)


def test_the_obstacle_has_no_physical_effect() -> None:
    sim = shared_sim()
    finals = []
    for sphere in (np.array([0.1, -0.25, 0.86]), np.array([0.0, 0.0, -1.0])):  # inside the can, or parked away
        sim.reset((0.1, -0.25), 0.0, sphere)
        for _ in range(5):
            sim.step(np.zeros(7))
        finals.append(sim.can_pos)
    np.testing.assert_allclose(finals[0], finals[1], atol=1e-9)


def test_sphere_and_upright_constraints_on_features() -> None:
    centers = torch.tensor([[0.0, 0.0, 1.0]]).expand(4, 3)
    features = torch.zeros(1, 4, 1, 7)
    features[..., 0:3] = torch.tensor([0.0, 0.0, 1.03])  # eef 3 cm from the centre: inside a 5 cm sphere
    features[..., 3:6] = torch.tensor([0.0, 0.5, 1.0])  # the can far away
    assert torch.allclose(SphereKeepOut(centers, 0.05).violation(features), torch.tensor(0.02), atol=1e-6)
    features[..., 6] = math.radians(20)
    assert float(UprightLimit(math.radians(15), 0.0).violation(features).max()) > 0
    features[0, :2, 0, 5] = LIFTED_Z - 0.01  # the first two predicted steps still under the lift height
    masked = UprightLimit(math.radians(15), 0.0, LIFTED_Z).violation(features)[0, :, 0]
    assert bool(torch.all(masked[:2] < 0)) and bool(torch.all(masked[2:] > 0))


def _edited_can_suite(tmp_path: Path, old: str, new: str) -> Path:
    """A copy of the `can` suite with its first `old` replaced by `new` (and its own scenes, not the frozen ones)."""
    text = Path(load_suite("can").path).read_text().replace(old, new, 1)
    path = tmp_path / "can_edited.toml"
    path.write_text(text.replace('scenes_file = "can_scenes.json"', ""))
    return path


def _suite_with(tmp_path: Path, line: str) -> Path:
    """The `can` suite with one more [options] line."""
    return _edited_can_suite(tmp_path, "[options]\n", f"[options]\n{line}\n")


def test_upright_from_grasped_plans_the_tilt_of_a_grasped_can_before_the_lift(tmp_path: Path) -> None:
    grasping = load_suite(str(_suite_with(tmp_path, 'upright_from = "grasped"'))).make_task()
    grasping.reset(SCENE)
    expert = CanExpert(Style(speed=0.8, hover=0.1, height=1.05, side=0.0, tilt=0.0, hesitation=0.0, goal=GOAL_XY),
                       np.random.default_rng(0))
    while not grasping.sim.grasped():
        grasping.step(expert.act(grasping.sim))
        assert grasping.t < MAX_STEPS
    assert not grasping.carried()  # in the fingers, still on the table
    limits = [c for c in grasping.constraints if isinstance(c, UprightLimit)]
    assert len(limits) == 1 and limits[0].min_height == LIFTED_Z
    lift = torch.zeros(1, 16, 7)
    lift[..., 2], lift[..., 6] = 1.0, 1.0  # straight up, fingers closed
    path = grasping.predictor()(lift)[0, :, 0]
    np.testing.assert_allclose((path[:, 5] - path[:, 2]).numpy(), grasping.sim.can_pos[2] - grasping.sim.eef_pos[2],
                               atol=1e-5)  # the predicted can rises with the eef
    assert float(path[-1, 5]) > LIFTED_Z
    carrying = load_suite("can").make_task()  # today's default: the limit only once the can is carried
    carrying.reset(SCENE)
    carrying.sim.restore(grasping.sim.get_state())
    assert carrying.sim.grasped() and not any(isinstance(c, UprightLimit) for c in carrying.constraints)


def test_an_unknown_upright_from_is_a_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="upright_from must be one of carried, grasped"):
        load_suite(str(_suite_with(tmp_path, 'upright_from = "lifted"'))).make_task()


def test_max_reach_is_planned_from_the_shoulder_and_never_judged(tmp_path: Path) -> None:
    assert not any(isinstance(c, ReachLimit) for c in load_suite("can").make_task().constraints)  # off by default
    task = load_suite(str(_suite_with(tmp_path, "max_reach = 0.88"))).make_task()
    task.reset(SCENE)
    limit, = [c for c in task.constraints if isinstance(c, ReachLimit)]
    np.testing.assert_allclose(limit.shoulder.numpy(), shoulder_of(task.sim), atol=1e-6)
    assert limit.max_reach == 0.88  # the arm starts well inside it
    stretched = torch.zeros(1, 1, 1, 7)
    stretched[..., 0:3] = limit.shoulder + torch.tensor([0.0, 0.6, -0.8])  # 1 m from the shoulder
    assert float(limit.violation(stretched)) == pytest.approx(0.12, abs=1e-5)
    assert float(limit.violation(stretched, margin=0.02)) == pytest.approx(0.12, abs=1e-5)  # no margin on top


def test_an_arm_beyond_its_reach_may_hold_or_come_back_but_not_go_farther(tmp_path: Path) -> None:
    """Past the limit (the arm went where the model did not foresee), holding still must stay feasible, or
    every particle would be infeasible and the other constraints could no longer tell plans apart."""
    task = load_suite(str(_suite_with(tmp_path, "max_reach = 0.1"))).make_task()  # every eef is beyond 0.1 m
    task.reset(SCENE)
    for _ in range(3):
        outcome = task.step(np.array([0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0]))  # moving, so the eef coasts on
    assert not outcome.violated and not outcome.overlap  # beyond the reach is untrusted, not a violation
    limit, = [c for c in task.constraints if isinstance(c, ReachLimit)]
    here = float(limit.distance(torch.as_tensor(task.sim.eef_pos, dtype=torch.float32)))
    assert here < limit.max_reach < here + 0.05
    predict = task.predictor()
    hold = torch.as_tensor(task.holding_chunk(task.horizon), dtype=torch.float32)[None]
    assert float(limit.violation(predict(hold)).max()) <= 0.0
    inward, outward = hold.clone(), hold.clone()
    inward[..., 0], outward[..., 0] = -1.0, 1.0  # the shoulder is behind the eef along x (towards -x)
    assert float(limit.violation(predict(inward)).max()) <= 0.0 < float(limit.violation(predict(outward)).max())


@pytest.mark.parametrize("value", ["-0.5", "3.0", '"far"', "true"])
def test_a_bad_max_reach_is_a_one_line_error(tmp_path: Path, value: str) -> None:
    with pytest.raises(UserError, match="can: max_reach must be"):
        load_suite(str(_suite_with(tmp_path, f"max_reach = {value}"))).make_task()


def test_executed_hits_are_violations_only_with_constraints_on(task: CanTask) -> None:
    for constraints_on in (True, False):
        task.reset(SCENE, constraints_on)
        task.path = type(task.path)(0.05, tuple(task.sim.eef_pos), (0.0, 0.0, 0.0), 40.0)  # parked on the eef
        outcome = task.step(np.zeros(7))
        assert outcome.overlap and outcome.violated == constraints_on
        assert (len(task.constraints) > 0) == constraints_on
    task.path = load_suite("can").make_task().path


def test_the_fitted_rollout_beats_a_cumulative_sum_and_is_differentiable(task: CanTask) -> None:
    """Measured here on the shipped demonstrations, then compared with what the fit recorded beside them."""
    dataset = rollout.DATA_DIR / "can_demos.npz"
    fitted = rollout.prediction_error(dataset, rollout.load("can"))
    naive = rollout.prediction_error(dataset, rollout.Coefficients(1.0, 0.0, 1.0, 0.0))  # cumulative sum
    assert fitted["mean_m"] < 0.25 * naive["mean_m"]
    record = json.loads(rollout.coefficients_file("can").read_text())["chunk_error"]
    assert fitted["mean_m"] == pytest.approx(record["mean_m"], rel=1e-5)  # the recorded fit is the shipped one
    task.reset(SCENE)
    actions = torch.zeros(3, 16, 7, requires_grad=True)
    features = task.predictor()(actions)
    assert features.shape == (3, 16, 1, 7)
    (grad,) = torch.autograd.grad(features[..., 0].sum(), actions)
    assert float(grad[..., 0].abs().sum()) > 0


def test_demo_episodes_are_deterministic_and_succeed() -> None:
    first, second = demo_episode(0, 3), demo_episode(0, 3)
    np.testing.assert_array_equal(first["action"], second["action"])
    assert first["success"] and first["obs"].shape[1] == OBS_DIM
    # The demonstration shows the retreat after the drop: the last steps open the gripper and rise well clear
    # of the can (obs: eef position first; object state from 9: can-to-eef offset, its quaternion, the can's
    # position 16..18).
    assert np.all(first["action"][-5:, 6] < 0) and first["obs"][-1, 2] - first["obs"][-1, 18] > 0.08


def test_the_expert_pauses_and_straightens_up_mid_transport() -> None:
    """From a point of a transport the data must show more than one way on (wait or go, tilted or upright),
    or steering the policy's noise has nothing to choose from."""
    sim = shared_sim()
    sim.reset((0.1, -0.25), 0.4, NO_OBSTACLE)
    style = Style(speed=0.8, hover=0.1, height=1.05, side=0.0, tilt=0.3, hesitation=0.06, goal=GOAL_XY)
    episode = run_expert(sim, CanExpert(style, np.random.default_rng(0)), MAX_STEPS)
    obs, action = episode["obs"], episode["action"]
    assert episode["success"]
    carried = (action[:, 6] > 0) & (obs[:, 18] > 0.95)
    still = carried[1:] & (np.linalg.norm(np.diff(obs[:, :3], axis=0), axis=1) < 0.003)
    runs_still = "".join("x" if s else "." for s in still).split(".")
    assert max(map(len, runs_still)) >= 4  # a pause of 4 steps or more
    wrist = Rotation.from_quat(obs[:, 3:7])
    tilt = np.degrees((wrist * wrist[0].inv()).magnitude())[carried]
    tilted, upright = np.flatnonzero(tilt > 10), np.flatnonzero(tilt < 3)
    straightened = upright[(upright > tilted[0])]
    assert len(straightened) and np.any(tilted > straightened[0])  # tilts, straightens up, tilts again


def test_bad_obstacle_options_are_one_line_errors(tmp_path: Path) -> None:
    path = _edited_can_suite(tmp_path, "radius = 0.05", "radius = -1")
    with pytest.raises(UserError, match="positive radius"):
        load_suite(str(path)).make_task()


def test_violation_unit_must_be_positive_and_scales_the_cost(tmp_path: Path) -> None:
    path = _edited_can_suite(tmp_path, "violation_unit = 0.002", "violation_unit = 0")
    with pytest.raises(UserError, match="'violation_unit' must be a finite number > 0"):
        load_suite(str(path))
    assert load_suite("can").semantic()["violation_unit"] == 0.002
    assert "violation_unit" not in load_suite("pusht").semantic()  # Push-T's run hashes are unchanged


def test_a_trial_starts_the_same_whatever_was_played_before(task: CanTask) -> None:
    task.reset(SCENE)
    first = task.observation()
    task.reset(Scene(1, 2, (0.05, -0.2, 1.0), ()))
    for _ in range(30):  # leave the arm, the gripper state and robosuite's observation cache elsewhere
        task.step(np.array([0.5, 0.3, -0.4, 0.2, 0.0, 0.1, 0.7]))
    task.reset(SCENE)
    np.testing.assert_array_equal(task.observation()["state"], first["state"])


@pytest.mark.parametrize("steerer", ["none", "best_of_n", "projection", "guided", "inspo"])
def test_every_steerer_plans_a_can_step_with_the_obstacle_in_the_way(task: CanTask, steerer: str) -> None:
    """Each steerer plans a context whose sphere sits on the end effector (projection once failed here on
    float64 chunks) and returns finite 7-D actions."""
    from inspo_bench.core import registry
    from inspo_bench.core.features import stack_history
    from inspo_bench.core.steerer import PlanContext

    suite = load_suite("can")
    planner = registry.steerer_class(steerer)(**({"np": 4, "kmax": 3} if steerer == "inspo" else {}))
    policy = registry.policy_factory(planner.default_policy)(suite, **({"nfe": 2} if steerer == "guided" else {}))
    task.reset(SCENE)
    task.path = type(task.path)(0.05, tuple(task.sim.eef_pos), (0.0, 0.0, 0.0), 40.0)
    try:
        obs = stack_history(task.features, [task.observation()] * suite.horizons.observe)
        ctx = PlanContext(policy=policy, obs=obs, predict=task.predictor(), constraints=task.constraints,
                          margin=suite.plan_margin, execute=suite.horizons.execute,
                          generator=torch.Generator().manual_seed(0), bounds=(task.action_low, task.action_high),
                          violation_unit=suite.violation_unit)
        planner.reset()
        plan = planner.plan(ctx)
    finally:
        task.path = load_suite("can").make_task().path
    assert plan.actions.shape[-1] == 7 and np.all(np.isfinite(plan.actions))


class _StillPolicy:
    """Test double: every noise gives the holding chunk (no move, gripper open), so no particle can steer."""

    nfe, noise_shape = 1, (16, 7)

    def encode(self, obs: object) -> torch.Tensor:
        return torch.zeros(1, 1)

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        chunk = 0.0 * noise
        chunk[..., 6] = -1.0
        return chunk


def _incoming(task: CanTask, monkeypatch: pytest.MonkeyPatch) -> None:
    """A sphere that arrives at the gripper from 20 cm in +x, 16 steps from now, while the arm stands still."""
    task.reset(SCENE)
    eef = task.sim.eef_pos
    monkeypatch.setattr(task, "path", ObstaclePath(0.06, tuple(eef), (0.2, 0.0, 0.0), 64.0, math.pi / 2))


def _plays_safely(task: CanTask, chunk: np.ndarray, steps: int = 16) -> bool:
    return not any(task.step(action).violated for action in chunk[:steps])


def test_evasive_backup_runs_when_holding_would_meet_the_sphere(task: CanTask, monkeypatch) -> None:
    """Holding still is judged (by the rollout model) and found (in MuJoCo) to meet the incoming sphere;
    INSPO's verified backup then runs the task's first feasible evasive chunk, which clears it in MuJoCo."""
    _incoming(task, monkeypatch)
    ctx = PlanContext(_StillPolicy(), {}, task.predictor(), task.constraints, 0.01, 8,
                      torch.Generator().manual_seed(0), (-1.0, 1.0), hold=task.holding_chunk(16),
                      evasive=task.evasive_chunks(16), hold_after=task.hold_after)
    assert ctx.evasive.shape == (24, 16, 7) and np.all(np.abs(ctx.evasive) <= 1.0)
    plan = InspoSteerer(np=4, kmin=1, kmax=2, feasible_on="chunk").plan(ctx)
    assert plan.info["n_feasible"] == 0 and plan.info["backup"] == EVADE and plan.info["feasible"]
    assert BACKUP_KINDS[plan.info["backup"]].endswith("evaded")
    assert _plays_safely(task, plan.actions)
    _incoming(task, monkeypatch)
    assert not _plays_safely(task, task.holding_chunk(16))
    off = InspoSteerer(np=4, kmin=1, kmax=2, feasible_on="chunk", evade="off").plan(ctx)
    assert off.info["backup"] == UNVERIFIED


def test_terminal_check_turns_down_a_chunk_that_ends_in_the_sphere_path(task: CanTask, monkeypatch) -> None:
    """The holding chunk is feasible for 8 steps but holding after it meets the sphere: `terminal = hold`
    turns it down, `terminal = evade` accepts it with an evasive continuation, kept as the next backup."""
    _incoming(task, monkeypatch)
    ctx = PlanContext(_StillPolicy(), {}, task.predictor(), task.constraints, 0.01, 8,
                      torch.Generator().manual_seed(0), (-1.0, 1.0), hold=task.holding_chunk(8),
                      evasive=task.evasive_chunks(8), hold_after=task.hold_after)
    short = _StillPolicy()
    short.noise_shape = (8, 7)
    ctx.policy = short
    assert InspoSteerer(np=4, kmin=1, kmax=2).plan(ctx).info["backup"] == PARTICLE
    held = InspoSteerer(np=4, kmin=1, kmax=2, terminal="hold").plan(ctx)
    assert held.info["terminal_rejected"] > 0 and held.info["backup"] != PARTICLE
    steerer = InspoSteerer(np=4, kmin=1, kmax=2, terminal="evade")
    evaded = steerer.plan(ctx)
    assert evaded.info["backup"] == PARTICLE and evaded.info["terminal_rejected"] == 0
    assert steerer.previous is not None and len(steerer.previous) == 16  # the chunk and its evasive tail
