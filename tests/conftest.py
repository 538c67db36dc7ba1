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
