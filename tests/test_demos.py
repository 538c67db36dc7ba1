from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from inspo_bench.core.errors import UserError
from inspo_bench.store import demos

DATASET = Path(__file__).resolve().parent.parent / "inspo_bench" / "data" / "pusht_demos.npz"


def _check_layout(data: np.lib.npyio.NpzFile) -> None:
    ends = data["episode_ends"]
    assert ends[-1] == len(data["obs"]) == len(data["action"]) == len(data["state"])
    assert np.all(np.diff(ends) > 0)
    assert data["obs"].shape[1] == 18 and data["action"].shape[1] == 2 and data["state"].shape[1] == 7


def test_demos_are_written_reproducibly(isolated: Path) -> None:
    a = demos.generate("pusht", 2, seed=5, workers=1, out=isolated / "a.npz")
    b = demos.generate("pusht", 2, seed=5, workers=1, out=isolated / "b.npz")
    assert a["attempted"] == 2 and a["succeeded"] == b["succeeded"]
    with np.load(isolated / "a.npz") as da, np.load(isolated / "b.npz") as db:
        _check_layout(da)
        np.testing.assert_array_equal(da["action"], db["action"])


def test_shipped_dataset_has_200_attempts_and_at_least_95_percent_success() -> None:
    with np.load(DATASET) as data:
        _check_layout(data)
        assert int(data["attempted"]) == 200
        assert len(data["episode_ends"]) >= 190  # kept episodes are the successes: >= 95% of the attempts


def test_a_shipped_demonstration_replays_to_success() -> None:
    """Success is not only recorded: replaying an episode's actions from its stored start reaches it again."""
    from inspo_bench.tasks.pusht.sim import PushTSim

    with np.load(DATASET) as data:
        end = int(data["episode_ends"][0])
        state, actions, recorded = data["state"][0], data["action"][:end], float(data["coverage"][0])
    sim = PushTSim()
    sim.reset(np.concatenate([state[:2], state[4:]]))
    sim.set_state(state[:2], state[2:4], state[4:])  # the exact stored pose (reset_to_state moves the block)
    best = 0.0
    for action in actions:
        sim.step(action)
        best = max(best, sim.coverage())
    assert best > 0.95 and best == pytest.approx(recorded, abs=1e-3)


def test_an_interrupted_generation_plays_only_the_missing_episodes(isolated: Path, monkeypatch) -> None:
    played: list[int] = []
    real = demos._episode

    def dies_after_two(job: tuple[str, int, int]) -> dict:
        if len(played) == 2:
            raise KeyboardInterrupt
        played.append(job[2])
        return real(job)

    monkeypatch.setattr(demos, "_episode", dies_after_two)
    with pytest.raises(KeyboardInterrupt):
        demos.generate("pusht", 3, seed=5, workers=1, out=isolated / "d.npz")
    assert len(list((isolated / "d.npz.parts").glob("*.npz"))) == 2 and not (isolated / "d.npz").exists()
    played.clear()
    monkeypatch.setattr(demos, "_episode", lambda job: (played.append(job[2]), real(job))[1])
    resumed = demos.generate("pusht", 3, seed=5, workers=1, out=isolated / "d.npz")
    assert played == [2]
    monkeypatch.setattr(demos, "_episode", real)
    demos.generate("pusht", 3, seed=5, workers=1, out=isolated / "e.npz")
    assert resumed["attempted"] == 3 and not (isolated / "d.npz.parts").exists()
    with np.load(isolated / "d.npz") as a, np.load(isolated / "e.npz") as b:
        for key in ("obs", "action", "state", "episode_ends", "episode_index"):
            np.testing.assert_array_equal(a[key], b[key])
        np.testing.assert_allclose(a["coverage"], b["coverage"], rtol=1e-12)  # shapely's area, last bits aside


def test_perturb_is_refused_where_the_expert_takes_none_and_when_negative() -> None:
    with pytest.raises(UserError, match="takes no --perturb"):
        demos.check_request("pusht", 2, 1, perturb=0.3)
    with pytest.raises(UserError, match="--perturb must be >= 0"):
        demos.check_request("pusht", 2, 1, perturb=-0.1)
