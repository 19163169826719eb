"""Subprocess smoke tests of every entry point: start, serve, SIGINT -> exit 0."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.replay import read_recording
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import spawn, stop, wait_alive


def _cli(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tosmnav", *argv], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("argv", [("router",), ("knowledge", "--site", "skku"), ("planner",)])
def test_service_stops_on_sigint_with_exit_0(argv: tuple[str, ...]) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    proc = spawn(*argv, "--listen", ep)
    name = argv[0]
    with open_session(ZenohSettings(connect=(ep,))) as s:
        wait_alive(s, Keys(), name, proc=proc)
    code, out = stop(proc)
    assert code == 0, out[-2000:]
    assert '"msg": "stopping"' in out or name == "router"


def test_up_status_sparql_plan_record(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    up = spawn("up", "--listen", ep)
    rec = None
    try:
        with open_session(ZenohSettings(connect=(ep,))) as s:
            wait_alive(s, Keys(), "knowledge", proc=up)
            wait_alive(s, Keys(), "planner", proc=up)
        rec_path = tmp_path / "cli.mcap"
        rec = spawn("record", str(rec_path), "--connect", ep)
        status = _cli("status", "--connect", ep)
        assert status.returncode == 0, status.stderr
        assert {line.split()[0] for line in status.stdout.splitlines()} >= {"knowledge", "planner"}
        q = _cli("sparql", "--connect", ep, "PREFIX t: <https://w3id.org/tosmnav/tosm#> ASK { t:kirobot1 a t:Robot }")
        assert q.returncode == 0, q.stderr
        assert json.loads(q.stdout)["boolean"] is True
        bad = _cli("sparql", "--connect", ep, "SELEKT")
        assert bad.returncode == 1 and "invalid_sparql" in bad.stderr
        plan = _cli("plan", "--connect", ep, "--robot", "kirobot1", "--task", "guidance", "--goal", "corridor11",
                    "--start", "corridor32")
        assert plan.returncode == 0, plan.stderr
        assert plan.stdout.startswith("solved_optimal: 7 behaviors")
        assert "(move_floor_using_elevator kirobot1 corridor35 corridor15 doorway317 doorway115 elevator2)" in plan.stdout
        # a recorder killed with -9 still leaves its complete chunks readable
        rec.send_signal(signal.SIGKILL)
        rec.wait()
        rec = None
        assert isinstance(read_recording(rec_path), list)
    finally:
        if rec is not None:
            stop(rec)
        code, out = stop(up, timeout=60)
    assert code == 0, out[-3000:]


def test_emit_pddl_writes_files_external_planners_read(tmp_path: Path) -> None:
    out = _cli("plan", "--robot", "kirobot1", "--task", "guidance", "--goal", "corridor11", "--start", "corridor32",
               "--emit-pddl", str(tmp_path))
    assert out.returncode == 0, out.stderr
    domain, problem = sorted(tmp_path.glob("*.pddl"))
    assert "(define (domain" in domain.read_text() and "(:durative-action goto_place" in domain.read_text()
    text = problem.read_text()
    assert "(isLocatedAt kirobot1 corridor32)" in text.replace("  ", " ") or "corridor32" in text
    import kairos

    result = kairos.solve(domain.read_text(), text, search="lama")
    assert result is not None


def test_replay_check_command(tmp_path: Path) -> None:
    from tests.replay.flows import GOLDEN

    golden = sorted(GOLDEN.glob("*.mcap"))[0]
    ok = _cli("replay", "--check", str(golden))
    assert ok.returncode == 0 and " 0 differences" in ok.stdout
