"""Shared fixtures: every test gets its own database and scene cache in a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from inspo_bench.cli import main


@pytest.fixture(autouse=True)
def isolated(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("INSPO_DB", f"sqlite:///{tmp_path / 'test.db'}")
    monkeypatch.setenv("INSPO_SCENE_CACHE", str(tmp_path / "scenes"))
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]):
    """Run the CLI in-process: returns (exit code, stdout, stderr)."""

    def invoke(*args: str) -> tuple[int, str, str]:
        code = main(list(args))
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return invoke


@pytest.fixture
def interrupt_after_first_write(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C right after a run's first episode row is written (as a user stops a run)."""
    from inspo_bench.engine import runs

    original = runs.db.write_episode
    calls = {"n": 0}

    def write_then_interrupt(*args, **kwargs):
        original(*args, **kwargs)
        calls["n"] += 1
        if calls["n"] == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr(runs.db, "write_episode", write_then_interrupt)
