"""`./run`'s install logic, with a stand-in virtualenv whose python and tosmnav only log their
arguments: the main job installs the project alone, tests and bench add their extras, a second
run installs nothing, a changed pyproject.toml installs again, and a failing install shows pip's
output that is otherwise kept out of sight."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def clone(tmp_path: Path) -> Path:
    """The script and pyproject.toml in a directory of their own, and a stand-in venv."""
    work = tmp_path / "clone"
    work.mkdir()
    shutil.copy(ROOT / "run", work / "run")
    shutil.copy(ROOT / "pyproject.toml", work / "pyproject.toml")
    bin_ = tmp_path / "venv" / "bin"
    bin_.mkdir(parents=True)
    for name in ("python", "tosmnav"):
        exe = bin_ / name
        exe.write_text(f'#!/bin/sh\necho "{name} $*" >> "$RUN_LOG"\n'
                       '[ -n "$PIP_FAILS" ] && [ "$3" = install ] && { echo "pip: no such wheel" >&2; exit 1; }\n'
                       '[ "$3" = install ] && echo "setuptools: editable install chatter" >&2\nexit 0\n')
        exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    return work


def _run(clone: Path, *argv: str, fail: bool = False) -> tuple[subprocess.CompletedProcess[str], list[str]]:
    log = clone.parent / "calls.log"
    log.unlink(missing_ok=True)
    env = {**os.environ, "TOSMNAV_VENV": str(clone.parent / "venv"), "RUN_LOG": str(log),
           "PIP_FAILS": "1" if fail else ""}
    out = subprocess.run(["bash", str(clone / "run"), *argv], capture_output=True, text=True, env=env, timeout=60)
    return out, log.read_text().splitlines() if log.exists() else []


def _installs(calls: list[str]) -> list[str]:
    return [c.split()[-1] for c in calls if " pip install " in c and "--upgrade pip" not in c]


def test_each_command_installs_what_it_needs_once(clone: Path) -> None:
    out, calls = _run(clone, "demo", "--out", "x")
    assert out.returncode == 0, out.stderr
    assert _installs(calls) == ["."] and calls[-1] == "tosmnav demo --out x"
    assert "chatter" not in out.stderr  # pip's output is kept in the log unless it fails
    out, calls = _run(clone, "demo")
    assert _installs(calls) == [] and calls == ["tosmnav demo"]
    out, calls = _run(clone, "tests", "-q")
    assert _installs(calls) == [".[test]"] and calls[-1] == "python -m pytest -q"
    out, calls = _run(clone, "tests")
    assert _installs(calls) == []
    out, calls = _run(clone, "bench", "--quick")
    assert _installs(calls) == [".[bench,test]"] and calls[-1] == "python -m bench --quick"
    out, calls = _run(clone, "tosmnav", "status")  # the main job's set is in already
    assert _installs(calls) == [] and calls == ["tosmnav status"]


def test_a_changed_pyproject_installs_again_and_forgets_the_rest(clone: Path) -> None:
    _run(clone, "tests")
    with open(clone / "pyproject.toml", "a") as f:
        f.write("\n# changed\n")
    _out, calls = _run(clone, "demo")
    assert _installs(calls) == ["."]
    _out, calls = _run(clone, "tests")
    assert _installs(calls) == [".[test]"]


def test_a_failing_install_shows_pips_output_and_stops(clone: Path) -> None:
    out, calls = _run(clone, "demo", fail=True)
    assert out.returncode == 1
    assert "pip: no such wheel" in out.stderr and "installing tosmnav failed" in out.stderr
    assert not any(c.startswith("tosmnav ") for c in calls)
    _out, calls = _run(clone, "demo")  # nothing was stamped: the next run tries again
    assert _installs(calls) == ["."]
