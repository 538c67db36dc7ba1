"""LIBERO-Spatial from the [libero] extra: the real tasks offline, the obstacle's geom groups, the expert,
the trials and their obstacle. Skipped without the extra (libero_gate.py says when they must run)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from libero_gate import needs_libero

from inspo_bench.core.errors import UserError
from inspo_bench.tasks.libero_spatial import libero as libero_env

pytestmark = needs_libero

AWAY = np.array([0.0, 0.0, -1.0])  # the obstacle out of every view


@pytest.fixture(scope="module", autouse=True)
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("libero")
    os.environ.setdefault("INSPO_LIBERO_CONFIG", str(folder))
    return folder


@pytest.fixture(scope="module")
def tasks(config: Path) -> tuple[libero_env.TaskInfo, ...]:
    return libero_env.spatial_tasks()


def test_the_ten_spatial_tasks_load_offline_with_their_instructions_and_init_states(tasks) -> None:
    assert len(tasks) == 10 and [t.index for t in tasks] == list(range(10))
    assert tasks[0].instruction == "pick up the black bowl between the plate and the ramekin and place it on the plate"
    assert all(t.instruction.startswith("pick up the black bowl") and t.bddl.is_file() for t in tasks)
    states = tasks[4].init_states()
    assert states.shape == (50, 92) and np.isfinite(states).all()
    assert (Path(os.environ["LIBERO_CONFIG_PATH"]) / "config.yaml").is_file()


def test_without_the_extra_a_libero_command_is_one_line_saying_how_to_install(monkeypatch) -> None:
    monkeypatch.setattr(libero_env, "available", lambda: False)
    libero_env.libero.cache_clear()
    try:
        with pytest.raises(UserError, match=r"\[libero\] extra: make install-libero"):
            libero_env.libero()
    finally:
        monkeypatch.undo()
        libero_env.libero.cache_clear()


def test_the_obstacle_is_drawn_only_when_rendered_and_never_changes_the_physics(tasks) -> None:
    from inspo_bench.tasks.libero_spatial.cameras import CAMERAS, LiberoCameras
    from inspo_bench.tasks.libero_spatial.sim import BOWL, LiberoSim

    task = tasks[0]
    sims = {rendered: LiberoSim(task, 0.05, rendered) for rendered in (False, True)}
    # LIBERO samples its fixtures' places: seeded, every world of a task has them in the same place
    assert np.array_equal(sims[False].env.sim.model.body_pos, sims[True].env.sim.model.body_pos)
    for sim in sims.values():
        sim.reset(0, AWAY)
        for _ in range(15):  # the same actions through the sphere's place: identical states
            sim.step(np.array([0.4, 0.3, -0.2, 0.0, 0.0, 0.0, -1.0]))
    assert np.array_equal(sims[False].get_state(), sims[True].get_state())
    state = sims[False].get_state()
    in_view = sims[False].pos(BOWL) + np.array([0.0, 0.0, 0.12])
    for rendered in (False, True):
        cameras = LiberoCameras(task, 0.05, rendered)
        seen, unseen = cameras.observe(state, in_view), cameras.observe(state, AWAY)
        assert seen["instruction"] == task.instruction and seen["agentview_image"].shape == (128, 128, 3)
        changed = [int((seen[f"{c}_image"] != unseen[f"{c}_image"]).any(-1).sum()) for c in CAMERAS]
        assert (min(changed) > 50) if rendered else (max(changed) == 0), (rendered, changed)


def test_the_scripted_expert_puts_the_bowl_on_the_plate(tasks) -> None:
    from inspo_bench.tasks.libero_spatial.expert import LiberoExpert, Style, run_expert
    from inspo_bench.tasks.libero_spatial.sim import LiberoSim

    sim = LiberoSim(tasks[0], 0.05, False)
    sim.reset(0, AWAY)
    rng = np.random.default_rng(1)
    episode = run_expert(sim, LiberoExpert(Style.sample(rng), rng), 220)
    assert episode["success"] and episode["state"].shape[1] == 92


def test_a_wander_moves_only_the_position_entries_and_only_while_the_arm_servos_to_a_target() -> None:
    from inspo_bench.tasks.libero_spatial.expert import Wander

    class Expert:
        phase = "carry"

    wander, action = Wander(0.4, np.random.default_rng(0)), np.array([0.9, -0.2, 0.0, 0.1, 0.0, 0.0, 1.0])
    moved = [wander(Expert(), action) for _ in range(20)]
    assert all(np.array_equal(m[3:], action[3:]) and np.abs(m[:3]).max() <= 1.0 for m in moved)
    assert np.abs(np.array(moved)[:, :3] - action[:3]).max() > 0.1
    Expert.phase = "grasp"
    assert np.array_equal(wander(Expert(), action), action)


def test_a_perturbed_demonstration_records_the_experts_commands_and_a_clean_one_is_the_plain_episode() -> None:
    from inspo_bench.tasks.libero_spatial.demos import demo_episode

    perturbed, plain = demo_episode(0, 0, perturb=0.4), demo_episode(0, 0)
    assert perturbed["wander"] > 0 and perturbed["success"]
    assert not np.array_equal(perturbed["state"][:40], plain["state"][:40])  # the arm went elsewhere
    assert np.abs(perturbed["action"]).max() <= 1.0
    clean = demo_episode(0, 1, perturb=0.4)  # episode 1 falls in the unperturbed share
    assert clean["wander"] == 0.0
    np.testing.assert_array_equal(clean["action"], demo_episode(0, 1)["action"])


def test_a_trial_is_a_task_and_a_seed_and_its_sphere_sweeps_across_the_nominal_carry_midway() -> None:
    from inspo_bench.core.spec import load_suite
    from inspo_bench.store.scenestore import frozen_scenes
    from inspo_bench.tasks.libero_spatial.scenes import generate_scene, shared_world
    from inspo_bench.tasks.libero_spatial.sim import BOWL, PLATE

    suite = load_suite("libero_spatial")
    scenes, _ = frozen_scenes(suite)
    assert [(int(s.init_state[0]), int(s.init_state[1]), int(s.init_state[2])) for s in scenes] == \
        [(task, 0, seed) for task in range(10) for seed in range(5)]
    assert len({s.seed for s in scenes}) == 50  # every trial its own noise
    assert all(s.init_state[3:] == scenes[5 * (s.index // 5)].init_state[3:] for s in scenes)  # a path per task
    assert generate_scene(0, 7) == scenes[7]  # the frozen file is the generator's output
    world = shared_world(1)
    world.reset(0, AWAY)
    bowl, plate = world.pos(BOWL), world.pos(PLATE)
    centre, sweep = np.array(scenes[7].init_state[3:6]), np.array(scenes[7].init_state[6:8])
    halfway = (bowl[:2] + plate[:2]) / 2
    assert np.linalg.norm(centre[:2] - halfway) < 0.08 and centre[2] > max(bowl[2], plate[2]) + 0.05
    assert abs(float(np.dot(sweep, (plate - bowl)[:2]))) < 0.3 * np.linalg.norm((plate - bowl)[:2])  # across it

    task = suite.make_task()
    task.reset(scenes[7])
    step = scenes[7].init_state[8]
    quarter = int(task.period) // 4  # a quarter sweep later the sphere is a whole amplitude away
    assert np.allclose(task.path.at(step), centre)
    assert np.linalg.norm(task.path.at(step + quarter) - centre) == pytest.approx(task.amplitude, abs=1e-3)
    assert task.sim.task.index == 1 and task.observation()["instruction"] == task.info.instruction


def test_the_rendered_suite_differs_only_in_drawing_the_sphere() -> None:
    from inspo_bench.core.spec import load_suite

    hidden, drawn = load_suite("libero_spatial"), load_suite("libero_spatial_rendered")
    assert hidden.scenes_file == drawn.scenes_file
    assert {**hidden.options, "render_obstacle": True} == drawn.options
    assert drawn.make_task().render_obstacle and not hidden.make_task().render_obstacle


def test_a_trial_plays_the_same_whatever_ran_before_it_in_the_world() -> None:
    from inspo_bench.tasks.libero_spatial.scenes import shared_world

    world = shared_world(4)
    actions = np.random.default_rng(0).uniform(-0.6, 0.6, size=(12, 7))

    def play(init: int, steps: int) -> list[np.ndarray]:
        world.reset(init, AWAY)
        seen = []
        for action in actions[:steps]:
            world.step(action)
            seen.append(np.concatenate([world.get_state(), world.eef_pos]))  # the state and what is observed
        return seen

    first = play(2, 12)
    play(7, 5)  # a trial of another length in between leaves robosuite's sensor clocks elsewhere
    assert all(np.array_equal(a, b) for a, b in zip(first, play(2, 12), strict=True))


def test_a_stored_demonstration_row_renders_in_its_own_tasks_world_what_was_seen_live() -> None:
    from inspo_bench.core.spec import load_suite
    from inspo_bench.store.scenestore import frozen_scenes

    suite = load_suite("libero_spatial")  # the sphere is never drawn here, so frames depend on the state only
    scenes, _ = frozen_scenes(suite)
    task = suite.make_task()
    task.reset(scenes[5])  # task 1
    for action in np.random.default_rng(1).uniform(-0.5, 0.5, size=(6, 7)):
        task.step(action)
    live, row = task.observation(), np.concatenate([[1.0], task.sim.get_state()])
    task.reset(scenes[0])  # another task's world in between
    task.restore(row)
    again = task.observation()
    assert task.info.index == 1 and again["instruction"] == live["instruction"]
    assert all(np.array_equal(live[name], again[name]) for name in live if name != "instruction")


def test_a_rendered_suite_draws_each_stored_row_with_its_own_distractor_sphere_near_the_grip_site() -> None:
    from inspo_bench.core.spec import load_suite
    from inspo_bench.store.scenestore import frozen_scenes
    from inspo_bench.tasks.libero_spatial.cameras import CAMERAS
    from inspo_bench.tasks.libero_spatial.task import DISTRACTOR_BOX, DISTRACTOR_CLEARANCE

    hidden, drawn = (load_suite(name).make_task() for name in ("libero_spatial", "libero_spatial_rendered"))
    scenes, _ = frozen_scenes(load_suite("libero_spatial"))
    hidden.reset(scenes[10])  # task 2
    rows = []
    for action in np.random.default_rng(2).uniform(-0.5, 0.5, size=(4, 7)):
        hidden.step(action)
        rows.append(np.concatenate([[2.0], hidden.sim.get_state()]))
    centres, seen = [], []
    for row in rows:
        hidden.restore(row)
        plain = hidden.observation()
        drawn.restore(row)
        offset = drawn.path.at(0) - drawn.sim.eef_pos
        assert np.all(offset >= np.array(DISTRACTOR_BOX[0]) - 1e-9) and np.all(offset <= DISTRACTOR_BOX[1])
        assert np.linalg.norm(offset) >= drawn.radius + DISTRACTOR_CLEARANCE
        with_sphere = drawn.observation()
        assert np.array_equal(plain["robot0_eef_pos"], with_sphere["robot0_eef_pos"])
        seen.append([not np.array_equal(plain[f"{c}_image"], with_sphere[f"{c}_image"]) for c in CAMERAS])
        centres.append(drawn.path.at(0))
    assert all(any(cameras) for cameras in seen), seen  # every row's sphere shows in a camera
    assert len({tuple(c) for c in centres}) == len(rows)  # a sphere of its own for each row
    drawn.restore(rows[0])
    assert np.array_equal(drawn.path.at(0), centres[0])  # the row alone decides where


def test_a_sweep_demonstration_goes_around_the_sphere_and_its_rows_keep_the_centre_the_rendered_suite_draws(
        ) -> None:
    from inspo_bench.core.spec import load_suite
    from inspo_bench.store.scenestore import frozen_scenes
    from inspo_bench.tasks.libero_spatial.demos import demo_episode
    from inspo_bench.tasks.libero_spatial.scenes import DEMO_SWEEP, nominal_crossing, sweep_path

    options = load_suite("libero_spatial_rendered").options["obstacle"]
    assert (options["radius"], options["amplitude"], options["period"]) == DEMO_SWEEP  # the trials' sweep
    episode = demo_episode(0, 12, perturb=0.4, sweep=1.0)  # task 2 from initial state 1
    assert episode["sweep"] and episode["success"] and 0 < episode["clearance"] < 0.1
    states = episode["state"]
    assert states.shape[1] == 1 + 92 + 3 and np.isfinite(states).all()
    centre = np.asarray(nominal_crossing(2, 1)[:3])
    assert np.all(np.linalg.norm(states[:, -3:] - centre, axis=1) <= DEMO_SWEEP[1] + 1e-9)  # across the carry
    hidden, drawn = (load_suite(name).make_task() for name in ("libero_spatial", "libero_spatial_rendered"))
    for row in states[::60]:
        drawn.restore(row)
        hidden.restore(row)
        assert np.array_equal(drawn.path.at(0), row[-3:]) and hidden.path.at(0)[2] < 0  # drawn there, or parked
        assert np.array_equal(drawn.sim.get_state(), row[1:-3])
    plain = demo_episode(0, 12, perturb=0.4)  # the same episode without the sphere: the old rows, unchanged
    assert plain["state"].shape[1] == 1 + 92 and "sweep" not in plain
    trial = frozen_scenes(load_suite("libero_spatial"))[0][10]
    assert hidden.path_of(trial) == sweep_path(nominal_crossing(2), *DEMO_SWEEP)  # the trials' path, shift 0


def test_sweep_is_a_share_and_only_libero_spatial_takes_it() -> None:
    from inspo_bench.store import demos

    with pytest.raises(UserError, match="--sweep is a share"):
        demos.check_request("libero_spatial", 2, 1, sweep=1.5)
    with pytest.raises(UserError, match="takes no --sweep"):
        demos.check_request("pusht", 2, 1, sweep=0.5)


@pytest.fixture(scope="module")
def two_demos(tmp_path_factory: pytest.TempPathFactory, config: Path) -> Path:
    from inspo_bench.store import demos

    dataset = tmp_path_factory.mktemp("demos") / "libero.npz"
    demos.generate("libero_spatial", 2, seed=0, workers=1, out=dataset)  # tasks 0 and 1
    return dataset


def test_an_image_policy_trains_on_rendered_demonstrations_with_their_instructions(cli, isolated: Path,
                                                                                  two_demos: Path) -> None:
    from inspo_bench.core.spec import load_suite
    from inspo_bench.policies.checkpoint import load_checkpoint
    from inspo_bench.training.frames import cached, rendered_rows, states_digest

    dataset = two_demos
    code, _, err = cli("train", "--task", "libero_spatial", "--obs", "image", "--policy", "drifting", "--dataset",
                       str(dataset), "--steps", "2", "--batch", "4", "--dims", "16,32", "--eval-every", "0",
                       "--final-episodes", "1", "--frame-every", "4", "--out", str(isolated / "p.pt"))
    assert code == 0, err
    suite = load_suite("libero_spatial")
    frames = cached(suite, suite.make_task().features, states_digest(dataset), every=4)
    with np.load(dataset) as data:
        ends, tasks, states = data["episode_ends"], data["task_index"], data["state"]
    rows = rendered_rows(ends, 4)  # each episode's steps 0, 4, 8, ...
    assert rows[0] == 0 and rows[np.searchsorted(rows, ends[0])] == ends[0] and np.all(np.diff(rows) <= 4)
    assert frames is not None and frames["agentview_image"].shape == (len(rows), 128, 128, 3)
    infos = libero_env.spatial_tasks()
    assert np.array_equal(frames["instruction"], [infos[int(states[r, 0])].instruction for r in rows])
    assert {str(t) for t in frames["instruction"]} == {infos[t].instruction for t in tasks}  # both tasks' words
    card = json.loads((isolated / "p.card.json").read_text())
    assert card["data"]["windows"] == len(rows)  # one window per rendered step, none without its frame
    data, _ = load_checkpoint(isolated / "p.pt")
    vocab = data["config"]["language"]["vocab"]
    assert "ramekin" in vocab and "plate" in vocab and data["config"]["language"]["features"] == ["instruction"]


def test_an_image_policy_trains_on_two_renderings_of_the_rows_one_with_distractor_spheres(cli, isolated: Path,
                                                                                        two_demos: Path) -> None:
    from inspo_bench.core.spec import load_suite
    from inspo_bench.training.frames import cached, states_digest

    base = ["train", "--task", "libero_spatial", "--obs", "image", "--policy", "drifting", "--dataset",
            str(two_demos), "--steps", "2", "--batch", "4", "--dims", "16,32", "--eval-every", "0",
            "--final-episodes", "0", "--frame-every", "8"]
    code, _, err = cli(*base, "--also-frames", "libero_spatial_state", "--out", str(isolated / "bad.pt"))
    assert code == 2 and "--also-frames libero_spatial_state" in err and not (isolated / "bad.pt").exists()
    code, _, err = cli(*base, "--also-frames", "libero_spatial_rendered", "--out", str(isolated / "m.pt"))
    assert code == 0, err
    features = load_suite("libero_spatial").make_task().features
    plain, distracted = (cached(load_suite(name), features, states_digest(two_demos), every=8)
                         for name in ("libero_spatial", "libero_spatial_rendered"))
    assert plain is not None and distracted is not None
    assert np.array_equal(plain["robot0_eef_pos"], distracted["robot0_eef_pos"])
    differs = [not np.array_equal(a, b) for a, b in zip(plain["agentview_image"], distracted["agentview_image"],
                                                         strict=True)]
    assert np.mean(differs) > 0.5  # most rows show their sphere (some place it behind the arm or out of view)
    card = json.loads((isolated / "m.card.json").read_text())
    assert card["config"]["also_frames"] == ["libero_spatial_rendered"]
    assert card["data"]["windows"] == len(plain["agentview_image"])  # windows are rows, not renderings


def test_a_state_policy_trains_on_the_object_state_restored_from_the_stored_rows(cli, isolated: Path,
                                                                                 two_demos: Path) -> None:
    from inspo_bench.core.spec import load_suite
    from inspo_bench.training.frames import cached, states_digest

    code, _, err = cli("train", "--task", "libero_spatial", "--obs", "state", "--policy", "drifting", "--dataset",
                       str(two_demos), "--steps", "2", "--batch", "4", "--dims", "16,32", "--eval-every", "0",
                       "--final-episodes", "1", "--out", str(isolated / "s.pt"))
    assert code == 0, err
    suite = load_suite("libero_spatial_state")  # LIBERO's rows are simulator states: the observation is rendered
    frames = cached(suite, suite.make_task().features, states_digest(two_demos))
    with np.load(two_demos) as data:
        stored = data["obs"]  # what the expert saw live, beside the state it was in
    assert frames is not None and frames["state"].shape == stored.shape == (len(stored), 79)
    assert np.abs(frames["state"][:, :3] - stored[:, :3]).max() < 5e-3  # the grip site, restored
    assert json.loads((isolated / "s.card.json").read_text())["spec"]["features"][1]["kind"] == "language"


def test_a_process_keeps_only_its_most_recently_used_worlds() -> None:
    from inspo_bench.tasks.libero_spatial.task import KEPT_WORLDS, _recent

    store: dict[int, str] = {}
    built: list[int] = []
    for key in (0, 1, 2, 0, 3, 0, 1):
        _recent(store, key, lambda key=key: built.append(key) or f"world {key}")
    assert len(store) == KEPT_WORLDS == 3 and list(store) == [3, 0, 1]  # 2 went first: least recently used
    assert built == [0, 1, 2, 3, 1]  # 0 was never dropped, 1 was (after 3 came) and was built again


def test_the_gripper_entry_is_a_target_level_that_robosuite_steps_toward() -> None:
    from inspo_bench.tasks.libero_spatial.sim import gripper_command

    # (commanded level, current level, the sign robosuite gets): the target is the nearest of the expert's
    # levels (-1, 0.2, 1), and within half a step (0.1) of it the fingers hold, so a policy's errors do not
    # add up step after step, nor does a 0.8 while carrying open the fingers
    for given, level, sent in ((0.2, 0.2, 0.0), (0.55, 0.2, 0.0), (0.65, 0.2, 1.0), (0.2, -1.0, 1.0),
                               (1.0, 1.0, 0.0), (0.8, 1.0, 0.0), (-1.0, 0.2, -1.0), (-0.35, 0.2, 0.0),
                               (-0.45, 0.2, -1.0), (3.0, 0.8, 1.0)):
        action = np.array([0.1, -0.2, 0.3, 0.0, 0.05, 0.0, given])
        command = gripper_command(action, level, 0.2)
        assert command[6] == sent and np.array_equal(command[:6], action[:6]) and action[6] == given
    assert gripper_command(np.r_[np.zeros(6), np.nan], 0.2, 0.2)[6] == 0.0  # a non-finite target: hold


def test_a_target_level_near_the_narrowed_one_keeps_the_fingers_where_they_are(tasks) -> None:
    from inspo_bench.tasks.libero_spatial.sim import NARROW, LiberoSim

    sim = LiberoSim(tasks[0], 0.05, False)
    sim.reset(0, AWAY)
    gripper = sim.gripper
    still = np.zeros(7)
    for _ in range(6):  # from open, six of robosuite's steps reach the approach's level
        sim.step(np.r_[still[:6], NARROW])
    assert gripper.current_action[-1] == pytest.approx(NARROW)
    for given in (0.27, 0.15, 0.2, 0.29):  # a policy's errors around it: the fingers stay
        sim.step(np.r_[still[:6], given])
        assert gripper.current_action[-1] == pytest.approx(NARROW)
    sim.step(np.r_[still[:6], -1.0])
    assert gripper.current_action[-1] == pytest.approx(NARROW - 0.2)


def test_the_expert_pinches_first_the_rim_point_of_its_tasks_order(tasks) -> None:
    """Task 4's bowl sits in a drawer: from its first initial state only some rim points lift it, and the task's
    order puts first the one that lifts from the most initial states, so its demonstrations agree."""
    from inspo_bench.tasks.libero_spatial.expert import RIM_CANDIDATES, RIM_ORDER, LiberoExpert, Style
    from inspo_bench.tasks.libero_spatial.sim import LiberoSim

    sim = LiberoSim(tasks[4], 0.05, False)
    sim.reset(0, AWAY)
    expert = LiberoExpert(Style.nominal(), np.random.default_rng(0))
    first = RIM_CANDIDATES[RIM_ORDER[4][0]]
    assert first != RIM_CANDIDATES[0] and expert.lifts(sim, *first) and not expert.lifts(sim, *RIM_CANDIDATES[0])
    expert.act(sim)
    assert expert.rim == first
    assert all(sorted(order) == list(range(len(RIM_CANDIDATES))) for order in RIM_ORDER.values())  # each tries all


def test_the_image_policy_reaches_for_the_bowl_its_instruction_names() -> None:
    """Task 2's first trial under its own instruction ("... from table center ...") and under task 1's ("... next
    to the ramekin ..."), which in this layout names the other black bowl: the shipped image policy closes its
    fingers by the bowl the words name, not the task's (benchmarks/libero_instruction_swap.py prints all 100
    pairs)."""
    from inspo_bench.core.spec import load_suite
    from inspo_bench.engine.worker import make_policy
    from inspo_bench.store.scenestore import frozen_scenes
    from inspo_bench.tasks.libero_spatial.reach import reach
    from inspo_bench.tasks.libero_spatial.scenes import SEEDS_PER_TASK

    suite = load_suite("libero_spatial")
    scene = frozen_scenes(suite)[0][2 * SEEDS_PER_TASK]  # task 2's first trial
    task, policy = suite.make_task(), make_policy("drifting", suite, None)
    words = [info.instruction for info in libero_env.spatial_tasks()]
    to_target, to_other = reach(task, policy, scene, words[2])
    assert to_target < 0.06 < 0.15 < to_other
    to_target, to_other = reach(task, policy, scene, words[1])
    assert to_other < 0.06 < 0.15 < to_target
