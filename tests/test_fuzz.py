"""Fuzzing the parsers: any suite file or command line gets a valid result or one clean line, exit 2."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from inspo_bench.cli import main
from inspo_bench.core.errors import UserError
from inspo_bench.core.spec import SUITES_DIR, SuiteSpec, load_suite
from inspo_bench.policies.checkpoint import load_checkpoint

VALID = (SUITES_DIR / "smoke.toml").read_text().splitlines()
VALUES = st.one_of(st.integers(-10**12, 10**12).map(str), st.floats(allow_nan=True).map(repr),
                   st.sampled_from(['""', '"x"', "true", "[]", "[1, 2]", "{}", "{ a = 1 }", "nan", "inf", "-0"]),
                   st.text(max_size=12))


@st.composite
def mutated_suite(draw: st.DrawFn) -> str:
    """The smoke suite with lines dropped, values replaced and junk inserted."""
    lines = list(VALID)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["drop", "value", "junk", "key"]))
        key = lines[i].split("=")[0].strip()
        if action == "drop":
            del lines[i]
        elif action == "value" and "=" in lines[i]:
            lines[i] = f"{key} = {draw(VALUES)}"
        elif action == "key":
            lines.insert(i, f"{draw(st.from_regex(r'[a-z_]{1,10}', fullmatch=True))} = {draw(VALUES)}")
        else:
            lines.insert(i, draw(st.text(max_size=30)))
        if not lines:
            break
    return "\n".join(lines)


def _load_text(text: str) -> SuiteSpec:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        return load_suite(str(path))


@settings(max_examples=300, deadline=None)
@given(st.one_of(mutated_suite(), st.text(max_size=200)))
def test_any_suite_file_loads_or_is_a_user_error(text: str) -> None:
    try:
        suite = _load_text(text)
    except UserError as exc:
        assert "\n" not in str(exc) or "TOML" in str(exc)
        return
    assert suite.max_steps >= 1 and suite.n_scenes >= 1 and suite.plan_margin >= 0
    assert 1 <= suite.horizons.execute <= suite.horizons.predict


@pytest.mark.parametrize("key, line, message", [
    ("max_steps", "max_step = 40", "unknown key 'max_step'"),
    ("max_steps", 'max_steps = "40"', "'max_steps' must be int"),
    ("execute", "execute = 99", "'horizons' need .* execute=99"),
    ("observe", "observe = 1.5", "'horizons.observe' must be int"),
    ("plan_margin", "plan_margin = -1", "'plan_margin' must be a finite number"),
    ("task", "", "missing key 'task'"),
])
def test_schema_messages_name_the_field(tmp_path: Path, key: str, line: str, message: str) -> None:
    lines = [line if old.split("=")[0].strip() == key else old for old in VALID]
    path = tmp_path / "case.toml"
    path.write_text("\n".join(lines))
    with pytest.raises(UserError, match=message):
        load_suite(str(path))


# Not --scene-seed: a valid seed generates a scene set of its own (any size, so --scenes 51 is no error) and
# then plays it; its bad values are checked in test_cli_errors.py.
FLAGS = ["--np", "--kmin", "--kmax", "--eta", "--lambda-reg", "--lambda-c", "--n", "--w", "--smooth", "--relin",
         "--nfe", "--fallback", "--workers", "--param"]
FLAG_VALUES = st.one_of(VALUES, st.lists(st.integers(-5, 64).map(str), min_size=1, max_size=3).map(",".join),
                        st.sampled_from(["np=3", "k", "=", "eta=abc", "least-violating", "closest"]))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(steerer=st.sampled_from(["none", "best_of_n", "projection", "guided", "inspo", "bon", "Inspo", ""]),
       flags=st.lists(st.tuples(st.sampled_from(FLAGS), FLAG_VALUES), max_size=4))
def test_any_run_command_line_is_a_clean_exit(capsys: pytest.CaptureFixture[str], tmp_path: Path, steerer: str,
                                               flags: list[tuple[str, str]]) -> None:
    # --scenes 51 exceeds the 50 frozen scenes: every valid combination ends in that clean error, after the
    # steerer, its parameters and the policy have all been validated, so nothing is ever played.
    argv = ["run", "--suite", "smoke", "--policy", "doubles:toy_policy", "--steerer", steerer, "--scenes", "51",
            "--db", f"sqlite:///{tmp_path / 'fuzz.db'}"]
    for flag, value in flags:
        argv += [flag, value]
    code = main(argv)
    err = capsys.readouterr().err.strip()
    event("reached the scene check" if "51 requested" in err else "refused earlier")
    assert code == 2, (argv, err)
    assert len(err.splitlines()) == 1 and err.startswith("error:") and "Traceback" not in err, (argv, err)


class _Payload:
    def __reduce__(self):  # what a malicious checkpoint would run on a plain torch.load
        return (os.system, ("echo pwned",))


def test_a_checkpoint_with_code_in_it_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "evil.pt"
    torch.save({"kind": "drifting", "config": _Payload()}, path)
    with pytest.raises(UserError, match="corrupt or not a checkpoint"):
        load_checkpoint(path)
