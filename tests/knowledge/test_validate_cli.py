"""`tosmnav validate`: findings as FILE:LINE lines, exit 1 on errors, one-line refusal of a missing file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from services.knowledge.sites import DATA_DIR


def _cli(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tosmnav", *argv], capture_output=True, text=True, timeout=120)


def test_validate_prints_file_line_findings_and_exits_1_on_errors(tmp_path: Path) -> None:
    ok = _cli("validate", str(DATA_DIR / "minimal.ttl"))
    assert ok.returncode == 0 and ok.stdout.strip().endswith("0 errors, 0 warnings"), ok.stderr
    bad = tmp_path / "site.ttl"
    text = (DATA_DIR / "minimal.ttl").read_text().replace("tosm:isConnectedTo tosm:room11", "tosm:isConectedTo tosm:room11")
    bad.write_text(text)
    out = _cli("validate", str(bad))
    line = next(i + 1 for i, t in enumerate(text.splitlines()) if "isConectedTo" in t)
    assert out.returncode == 1
    assert f"{bad}:{line}: error: doorway11: unknown property tosm:isConectedTo; did you mean tosm:isConnectedTo?" \
        in out.stdout.splitlines()


def test_validate_of_a_missing_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    out = _cli("validate", str(tmp_path / "nope.ttl"))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().count("\n") == 0 and "cannot read" in out.stderr
