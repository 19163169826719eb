"""Layout files, the shipped configs and `tosmnav site`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import tomllib
from pathlib import Path

import pytest
import zenoh

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import wait_alive
from tosmnav.cmd_deploy import write_secure_configs
from tosmnav.deploy.layout import LayoutError, Restart, load_layout, parse_layout
from tosmnav.processes import spawn

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "deploy"


def test_two_machine_layout_gives_each_host_its_commands() -> None:
    lay = load_layout(DEPLOY / "layouts" / "two-machines.toml")
    assert lay.hosts == ("robot1", "server")
    server = lay.for_host("server")
    assert [p.name for p in server] == ["router", "knowledge", "planner-1", "planner-2"]
    kb = lay.get("knowledge")
    assert kb.argv()[:2] == ["knowledge", "--mode"] and "client" in kb.argv()
    assert kb.config == "/etc/tosmnav/zenoh/knowledge.json5"
    assert kb.argv()[-4:] == ["--site", "paper", "--store", "/var/lib/tosmnav/knowledge"]
    assert "connect/exit_on_failure:false" in kb.argv()  # wait for the router instead of exiting
    gw = lay.for_host("robot1")[0]
    assert gw.config == "/etc/tosmnav/zenoh/gateway.json5" and gw.restart is Restart.ON_FAILURE
    router = lay.get("router")
    assert router.mode == "router" and router.config == "/etc/tosmnav/zenoh/router.json5"
    assert "--connect" not in router.argv()


def test_three_host_layout_puts_a_planner_and_a_read_replica_on_each_worker() -> None:
    lay = load_layout(DEPLOY / "layouts" / "three-hosts.toml")
    assert lay.hosts == ("server", "worker1", "worker2")
    assert [p.name for p in lay.for_host("server")] == ["router", "knowledge"]
    assert "--store" in lay.get("knowledge").argv() and "--replica" not in lay.get("knowledge").argv()
    for i, host in ((1, "worker1"), (2, "worker2")):
        assert [p.name for p in lay.for_host(host)] == [f"planner-{i}", f"knowledge-replica-{i}"]
        rep = lay.get(f"knowledge-replica-{i}")
        assert rep.identity == "knowledge-replica" and rep.config == "/etc/tosmnav/zenoh/knowledge-replica.json5"
        assert rep.argv()[0] == "knowledge" and rep.argv()[-1] == "--replica" and "--store" not in rep.argv()
    # the replica's identity has its shipped configs (the router's ACL knows it)
    for auth in ("mtls", "usrpwd"):
        assert (DEPLOY / "zenoh" / "secure" / auth / "knowledge-replica.json5").exists()


@pytest.mark.parametrize("data, fragment", [
    ({"process": []}, "at least one"),
    ({"process": [{"service": "planner", "host": "a"}]}, "needs connect"),
    ({"process": [{"service": "teleport", "host": "a"}]}, "not one of"),
    ({"process": [{"service": "router", "host": "a", "mode": "client"}]}, "router's mode"),
    ({"defaults": {"connect": ["tcp/h:1"]}, "process": [{"service": "planner", "host": "a"},
                                                       {"service": "planner", "host": "b"}]}, "unique"),
    ({"defaults": {"connect": ["nohost"]}, "process": [{"service": "planner", "host": "a"}]}, "must look like"),
    ({"process": [{"service": "router", "host": "all"}]}, "host must be"),
    ({"process": [{"service": "router", "host": "a", "colour": "red"}]}, "unknown field"),
    ({"defaults": {"connect": ["tcp/h:1"], "config": "/x/{nope}.json5"},
      "process": [{"service": "planner", "host": "a"}]}, "substituted"),
    ({"defaults": {"connect": ["tcp/h:1"]}, "process": [{"service": "planner", "host": "a", "restart": "always"}]},
     "restart"),
])
def test_layout_mistakes_say_what_to_fix(data: dict, fragment: str) -> None:
    with pytest.raises(LayoutError) as exc:
        parse_layout(data)
    assert fragment in exc.value.message


def test_unknown_host_lists_the_hosts() -> None:
    lay = load_layout(DEPLOY / "layouts" / "two-machines.toml")
    with pytest.raises(LayoutError, match="robot1, server"):
        lay.for_host("robot9")


def test_every_shipped_config_parses_and_layouts_load() -> None:
    files = sorted(DEPLOY.rglob("*.json5"))
    assert len(files) >= 17
    for f in files:
        zenoh.Config.from_file(str(f))
    for f in (DEPLOY / "layouts").glob("*.toml"):
        load_layout(f)
        tomllib.loads(f.read_text())


@pytest.mark.parametrize("auth", ["mtls", "usrpwd"])
def test_shipped_secure_configs_are_what_the_generator_writes(tmp_path: Path, auth: str) -> None:
    write_secure_configs(Path("/etc/tosmnav/certs"), tmp_path, auth=auth, listen=["tls/0.0.0.0:7447"],
                         connect=["tls/site-router:7447"])
    shipped = DEPLOY / "zenoh" / "secure" / auth
    for f in tmp_path.iterdir():
        assert (shipped / f.name).read_text() == f.read_text(), \
            f"{shipped / f.name} drifted: regenerate with tosmnav secure-config (deploy/README.md)"


def test_site_runs_a_one_host_layout_and_restarts_a_killed_service(tmp_path: Path) -> None:
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    layout = tmp_path / "site.toml"
    layout.write_text(f'''namespace = "tosm"
[defaults]
mode = "peer"
connect = ["{ep}"]
[[process]]
name = "router"
host = "here"
service = "router"
listen = ["{ep}"]
[[process]]
name = "planner"
host = "here"
service = "planner"
''')
    site = spawn("site", "--layout", str(layout), "--host", "here", "--log-dir", str(tmp_path / "logs"),
                 out=subprocess.PIPE, err=subprocess.PIPE)
    keys = Keys("tosm")
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, keys, "planner", proc=site)
            # kill -9 the planner child: the supervisor starts it again
            started = _wait_line(site, '"process": "planner", "pid"')
            pid = json.loads(started)["pid"]
            os.kill(pid, signal.SIGKILL)
            restarted = _wait_line(site, '"starts": 2')
            assert '"process": "planner"' in restarted
            wait_alive(s, keys, "planner", proc=site)
    finally:
        site.send_signal(2)
        out, err = site.communicate(timeout=60)
    assert site.returncode == 0, err.decode()[-2000:]
    assert b"tosmnav site: here runs router, planner" in out


def _wait_line(proc: subprocess.Popen[bytes], text: str) -> str:
    """The supervisor's next stderr log line containing `text` (its JSON log, line by line)."""
    assert proc.stderr is not None
    seen = []
    for raw in proc.stderr:
        line = raw.decode(errors="replace")
        seen.append(line)
        if text in line:
            return line
    raise AssertionError(f"{text!r} never logged:\n{''.join(seen[-20:])}")
