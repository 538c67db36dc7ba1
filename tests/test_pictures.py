"""Pictures of what happened: strips, videos, plots and the HTML report, all replayed from the database.

The report test opens the page in headless Chromium (Debian's `chromium`, installed by `.ci/run`); it is
skipped where no browser is installed unless INSPO_REQUIRE_BROWSER=1 (CI sets it).
"""

from __future__ import annotations

import os
import re
import shutil
import sqlite3
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from inspo_bench.analysis import replay as replay_module
from inspo_bench.cli import main
from inspo_bench.core.errors import UserError

SMOKE_RUNS = (("--steerer", "none"), ("--steerer", "inspo", "--np", "4", "--kmax", "3"))


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Runs 1 (unsteered) and 2 (INSPO) on the smoke suite, played once for the whole module."""
    path = tmp_path_factory.mktemp("smoke") / "smoke.db"
    for args in SMOKE_RUNS:
        assert main(["run", "--suite", "smoke", *args, "--db", f"sqlite:///{path}"]) == 0
    return path


@pytest.fixture
def smoke_db(smoke_runs: Path, isolated: Path) -> Path:
    """A copy of the smoke runs as this test's database (each test starts with an empty frame cache)."""
    shutil.copy(smoke_runs, isolated / "test.db")
    return isolated / "test.db"


def _one_error_line(err: str) -> bool:
    """One `error:` line and no traceback (a progress bar may stand above it)."""
    return sum(line.startswith("error:") for line in err.splitlines()) == 1 and "Traceback" not in err


def _not_blank(path: Path) -> bool:
    pixels = np.asarray(Image.open(path).convert("L"), dtype=float)
    return pixels.std() > 10.0


def test_figure_replays_one_row_per_method_and_then_reads_the_cache(cli, smoke_db: Path, isolated: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    code, out, err = cli("figure", "--suite", "smoke", "--scene", "1", "--frames", "3", "--size", "64",
                         "--out", "strip.png")
    assert code == 0, err
    assert "2 runs: 1, 2" in out and _not_blank(isolated / "strip.png")
    height = Image.open(isolated / "strip.png").height
    assert height > 2 * 64  # two rows of frames
    cached = list((isolated / "results/cache/frames").rglob("*.png"))
    assert len(cached) >= 2 * 3 and list((isolated / "results/cache/frames").rglob("outcome.json"))

    def no_simulation(run):  # the second figure of the same episodes must not re-simulate
        raise AssertionError("re-simulated a cached episode")

    monkeypatch.setattr(replay_module, "_worker_for", no_simulation)
    assert cli("figure", "--suite", "smoke", "--scene", "1", "--frames", "3", "--size", "64",
               "--out", "again.png")[0] == 0
    assert Image.open(isolated / "again.png").size == Image.open(isolated / "strip.png").size


def test_a_replay_that_does_not_reproduce_the_stored_episode_is_an_error(cli, smoke_db: Path) -> None:
    with sqlite3.connect(smoke_db) as db:
        db.execute("update episodes set steps = steps - 1 where run_id = 2 and scene_index = 0")
    code, _, err = cli("figure", "--suite", "smoke", "--runs", "2", "--scene", "0", "--size", "64")
    assert code == 2 and "did not reproduce the stored episode" in err and _one_error_line(err)


@pytest.mark.parametrize(("args", "message"), [
    (("video", "99", "--scene", "0"), "no run 99"),
    (("video", "2", "--scene", "7"), "has no finished episode for scene 7"),
    (("figure", "--suite", "smoke", "--scene", "7"), "has played scene 7"),
    (("figure", "--suite", "smoke", "--scene", "3", "--scenes", "2"), "outside the scene set"),
    (("figure", "--suite", "can", "--runs", "1"), "is a run of suite 'smoke'"),
    (("figure", "--suite", "smoke", "--runs", "1,x"), "--runs must be run ids"),
    (("video", "2", "--format", "avi"), "--format must be mp4 or gif"),
    (("video", "2", "--format", "gif", "--out", "clip.mp4"), "must end in .gif"),
    (("figure", "--suite", "smoke", "--out", "strip.jpg"), "must end in .png"),
])
def test_bad_picture_requests_are_one_line(cli, smoke_db: Path, args: tuple[str, ...], message: str) -> None:
    code, _, err = cli(*args)
    assert code == 2 and message in err and _one_error_line(err), err


def test_cached_frames_of_an_episode_that_no_longer_matches_its_row_are_not_used(cli, smoke_db: Path) -> None:
    args = ("figure", "--suite", "smoke", "--runs", "2", "--scene", "0", "--size", "64")
    assert cli(*args)[0] == 0  # cached now
    with sqlite3.connect(smoke_db) as db:  # another database's row under the same configuration
        db.execute("update episodes set task_score = task_score + 1 where run_id = 2 and scene_index = 0")
    code, _, err = cli(*args)
    assert code == 2 and "did not reproduce the stored episode" in err


def test_a_run_whose_checkpoint_is_missing_cannot_be_replayed(cli, smoke_db: Path) -> None:
    with sqlite3.connect(smoke_db) as db:
        db.execute("update runs set checkpoint_sha256 = 'f00d' || substr(checkpoint_sha256, 5) where id = 2")
    code, _, err = cli("video", "2", "--scene", "0")
    assert code == 2 and "that checkpoint is missing" in err


def test_video_as_mp4_and_gif(cli, smoke_db: Path, isolated: Path) -> None:
    import imageio.v2 as imageio

    assert cli("video", "2", "--scene", "0", "--every", "4", "--size", "64", "--out", "ep.mp4")[0] == 0
    reader = imageio.get_reader(isolated / "ep.mp4")
    assert reader.count_frames() == 40 // 4 + 1  # smoke episodes run 40 steps; frames at 0, 4, ..., 40
    assert _not_blank_array(reader.get_data(5))
    assert cli("video", "2", "--scene", "0", "--every", "4", "--size", "64", "--format", "gif",
               "--out", "ep.gif")[0] == 0
    assert Image.open(isolated / "ep.gif").n_frames == 11


def _not_blank_array(frame: np.ndarray) -> bool:
    return float(np.asarray(frame, dtype=float).std()) > 10.0


def test_plots_of_a_sweep_and_the_tradeoff(cli, smoke_db: Path, isolated: Path) -> None:
    assert cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "2", "--kmax", "3")[0] == 0
    code, _, err = cli("plots", "--out", "plots")
    assert code == 0, err
    written = sorted(p.name for p in (isolated / "plots").glob("*.png"))
    assert written == ["smoke_frozen_inspo_np.png", "smoke_frozen_tradeoff.png"]
    assert all(_not_blank(isolated / "plots" / name) for name in written)


def test_report_is_one_page_that_a_browser_shows(cli, smoke_db: Path, isolated: Path) -> None:
    code, _, err = cli("report", "--scene", "1", "--size", "64", "--frames", "3", "--out", "site")
    assert code == 0, err
    page = (isolated / "site/index.html").read_text()
    assert page.count("<table>") == 3  # the smoke table, INSPO paired against the unsteered run, provenance
    assert "Paired on the shared scenes" in page
    images = re.findall(r"<img alt='([^']+)' src='data:image/png;base64,", page)
    assert "trajectory strip" in images and "smoke_frozen_tradeoff" in images
    videos = re.findall(r"<video controls preload='metadata' src='(videos/[^']+\.mp4)'>", page)
    assert len(videos) == 1 and (isolated / "site" / videos[0]).stat().st_size > 1000
    assert page.count("<div class='scroll'><table>") == 3, "wide tables scroll in their own box"
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        if os.environ.get("INSPO_REQUIRE_BROWSER"):
            pytest.fail("INSPO_REQUIRE_BROWSER is set but no chromium is installed")
        pytest.skip("no chromium here (CI installs Debian's)")
    shot = isolated / "shot.png"
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", f"--screenshot={shot}",
                    "--window-size=1280,1600", (isolated / "site/index.html").as_uri()],
                   check=True, capture_output=True, timeout=120)
    assert _not_blank(shot)
    top = np.asarray(Image.open(shot).convert("L"))[:400]
    assert (top < 128).mean() > 0.005  # text and table lines near the top: the page rendered, not a blank


def test_an_inline_report_is_one_file_with_its_video_inside(cli, smoke_db: Path, isolated: Path) -> None:
    code, _, err = cli("report", "--scene", "1", "--size", "64", "--frames", "3", "--inline", "--out", "one.html")
    assert code == 0, err
    page = (isolated / "one.html").read_text()
    assert page.count("<video controls preload='metadata' src='data:video/mp4;base64,") == 1
    assert not (isolated / "videos").exists() and not (isolated / "report_files").exists()


def test_a_replay_rebuilds_the_fast_path_and_device_the_run_planned_with(cli, isolated: Path) -> None:
    """A --fast (or --device) run is replayed as it ran: the rebuilt recipe carries both, and a device this
    machine lacks is refused with the run named."""
    import sqlite3

    from sqlalchemy import create_engine

    from inspo_bench.analysis import replay

    assert cli("run", "--suite", "smoke", "--steerer", "inspo", "--np", "2", "--kmax", "2", "--n-scenes", "1")[0] == 0
    engine = create_engine(f"sqlite:///{isolated / 'test.db'}")
    run, _ = replay.load_run(engine, 1)
    assert not replay.recipe_of(run).fast and replay.recipe_of(run).device == "cpu"
    with sqlite3.connect(isolated / "test.db") as conn:
        conn.execute("update runs set config = json_set(config, '$.fast', json('true'), '$.device', 'cuda')")
    run, _ = replay.load_run(engine, 1)
    recipe = replay.recipe_of(run)
    assert recipe.fast is True and recipe.device == "cuda" and recipe.params["np"] == 2
    import torch

    if not torch.cuda.is_available():
        with pytest.raises(UserError, match=r"run 1 .*--fast --device cuda.* cannot be replayed as it ran"):
            replay._worker_for(run)
