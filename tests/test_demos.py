from __future__ import annotations

from pathlib import Path

import numpy as np

from inspo_bench import demos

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
        assert len(data["episode_ends"]) >= 190
        assert np.all(data["coverage"] > 0.95)
