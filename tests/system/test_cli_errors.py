"""Bad input to the command line: one line on stderr naming the problem, a non-zero exit, never a
traceback; and a silent query told apart from a missing service where it can be."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import spawn, stop, wait_alive

ROOT = Path(__file__).resolve().parents[2]


def _cli(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tosmnav", *argv], capture_output=True, text=True, timeout=timeout)


def _one_line_error(out: subprocess.CompletedProcess[str], *expected: str) -> str:
    assert out.returncode != 0, out.stdout
    assert "Traceback" not in out.stderr, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, out.stderr
    for e in expected:
        assert e in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize(("argv", "expected"), [
    (("sparql", "@/nonexistent/query.rq"), ("tosmnav sparql: cannot use /nonexistent/query.rq",
                                            "No such file")),
    (("status", "--connect", "127.0.0.1:7447"), ("bad configuration", "must look like tcp/127.0.0.1:7447")),
    (("status", "--cfg", "no-colon-here"), ("bad configuration", "expected KEY:VALUE")),
    (("status", "--cfg", "mode:[["), ("bad configuration", "not JSON5 (expected")),
    (("status", "--config", "/nonexistent/zenoh.json5"), ("bad configuration", "/nonexistent/zenoh.json5",
                                                          "does not exist")),
    (("replay", "/nonexistent/run.mcap"), ("tosmnav replay: cannot use /nonexistent/run.mcap",)),
    (("replay", "--check", "/nonexistent/run.mcap"), ("tosmnav replay: cannot use /nonexistent/run.mcap",)),
    (("scenarios", "--only", "nosuch"), ("no scenario nosuch", "known: listing1", "skku-coffee")),
])
def test_bad_input_gets_one_line_and_a_non_zero_exit(argv: tuple[str, ...], expected: tuple[str, ...]) -> None:
    _one_line_error(_cli(*argv), *expected)


def test_a_reader_that_goes_away_ends_the_output_without_a_traceback() -> None:
    """`tosmnav site --print | head -1`, with the reader gone before the first line."""
    r, w = os.pipe()
    os.close(r)
    try:
        out = subprocess.run([sys.executable, "-m", "tosmnav", "site", "--layout",
                              str(ROOT / "deploy/layouts/one-host.toml"), "--host", "all", "--print"],
                             stdout=w, stderr=subprocess.PIPE, text=True, timeout=60)
    finally:
        os.close(w)
    assert out.returncode == 141
    assert out.stderr == ""


def test_no_service_and_a_denied_query_read_differently(tmp_path: Path) -> None:
    """A router whose access control drops SPARQL queries: the knowledge service is alive, so the
    client says the query may be denied; the planner is not running, so it says no planner answers."""
    acl = tmp_path / "router.json5"
    acl.write_text("""{ access_control: { enabled: true, default_permission: "allow",
      rules: [{ id: "no_sparql", permission: "deny", flows: ["ingress"], messages: ["query"],
                key_exprs: ["tosm/knowledge/sparql"] }],
      subjects: [{ id: "loopback", interfaces: ["lo"] }],
      policies: [{ rules: ["no_sparql"], subjects: ["loopback"] }] } }""")
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = spawn("router", "--config", str(acl), "--listen", ep)
    knowledge = spawn("knowledge", "--connect", ep)
    try:
        with open_session(ZenohSettings(connect=(ep,))) as s:
            wait_alive(s, Keys(), "knowledge", proc=knowledge)
        denied = _one_line_error(_cli("sparql", "--connect", ep, "--timeout", "3", "ASK {}"),
                                 "forbidden", "knowledge service is up but sent no reply", "access control")
        missing = _one_line_error(_cli("plan", "--connect", ep, "--timeout", "3", "--robot", "kirobot1",
                                       "--task", "guidance", "--goal", "corridor11"),
                                  "unavailable", "no planner service answers tosm/planner/plan")
        assert denied != missing
    finally:
        codes = [stop(knowledge)[0], stop(router)[0]]
    assert codes == [0, 0]


def test_gateway_with_the_ros2_driver_runs_without_a_config() -> None:
    """Default per-robot ROS 2 settings (namespace /<robot>, domain 0): it comes up and stops cleanly."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    knowledge = spawn("knowledge", "--listen", ep)
    gateway = spawn("gateway", "--driver", "ros2", "--robots", "kirobot1", "--connect", ep)
    try:
        with open_session(ZenohSettings(connect=(ep,))) as s:
            wait_alive(s, Keys(), "gateway", proc=gateway)
    finally:
        (gcode, gout), (kcode, _) = stop(gateway), stop(knowledge)
    assert gcode == 0 and kcode == 0, gout[-2000:]
    assert '"driver": "ros2"' in gout


def test_an_unknown_driver_is_one_line() -> None:
    _one_line_error(_cli("gateway", "--driver", "nosuch", "--connect", f"tcp/127.0.0.1:{free_port()}",
                         timeout=120), "unknown driver 'nosuch'", "known: ros2, sim")
