"""`tosmnav up` starts the whole site, so the README's first steps work after it; a service that
dies at start is reported with its own error."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import spawn, stop, wait_alive


def _cli(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tosmnav", *argv], capture_output=True, text=True, timeout=timeout)


def test_up_starts_every_service_and_the_readme_plan_and_run_work() -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    up = spawn("up", "--listen", ep)
    try:
        with open_session(ZenohSettings(connect=(ep,))) as s:
            for name in ("knowledge", "planner", "gateway", "perception"):
                wait_alive(s, Keys(), name, timeout=180, proc=up)
        robots = _cli("robots", "--connect", ep)
        assert robots.returncode == 0, robots.stderr
        assert any(ln.split()[:3] == ["kirobot1", "DifferentialRobot", "corridor11"] for ln in robots.stdout.splitlines())
        places = _cli("places", "--robot", "kirobot1", "--connect", ep)
        assert places.returncode == 0, places.stderr
        assert "corridor32" in places.stdout.split() and "sidewalk1" not in places.stdout.split()
        # the README's example: a real route from where the map has kirobot1, not from its goal
        plan = _cli("plan", "--robot", "kirobot1", "--task", "guidance", "--goal", "corridor32", "--connect", ep)
        assert plan.returncode == 0, plan.stderr
        lines = plan.stdout.splitlines()
        assert lines[0].startswith("solved_optimal: 7 behaviors"), plan.stdout
        assert lines[1].split() == ["1", "(goto_place", "kirobot1", "corridor11", "corridor13)"]
        assert "move_floor_using_elevator kirobot1 corridor15 corridor35" in plan.stdout
        assert lines[-1].split()[-1] == "corridor32)"
        run = _cli("run", "--robot", "kirobot1", "--task", "guidance", "--goal", "corridor32", "--quiet",
                   "--connect", ep)
        assert run.returncode == 0, run.stdout + run.stderr
        assert "result: succeeded at corridor32; 7 behaviors" in run.stdout
    finally:
        code, out = stop(up, timeout=60)
    assert code == 0, out[-3000:]


def test_up_reports_the_error_of_a_service_that_dies() -> None:
    out = _cli("up", "--listen", f"tcp/127.0.0.1:{free_port()}", "--site", "/nonexistent/site.ttl")
    assert out.returncode == 2
    assert "knowledge exited with code 2" in out.stderr
    assert "no site '/nonexistent/site.ttl': cannot read the file" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_up_with_a_broken_site_file_prints_the_reason_with_its_line(tmp_path: Path) -> None:
    from services.knowledge.sites import DATA_DIR

    text = (DATA_DIR / "minimal.ttl").read_text()
    bad = tmp_path / "site.ttl"
    bad.write_text(text.replace("tosm:room11 rdf:type tosm:Office", "tosm:room11 rdf:type tosm:Ofice"))
    line = next(i + 1 for i, t in enumerate(bad.read_text().splitlines()) if "tosm:Ofice" in t)
    out = _cli("up", "--listen", f"tcp/127.0.0.1:{free_port()}", "--site", str(bad), "--services", "knowledge")
    assert out.returncode == 2 and "knowledge exited with code 2" in out.stderr
    assert f"{bad}:{line}: error: room11: unknown class tosm:Ofice; did you mean tosm:Office?" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
