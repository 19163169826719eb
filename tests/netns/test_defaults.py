"""Safe network defaults, seen from another host (a network namespace): a default `tosmnav up`
listens on loopback only and nothing of it can be reached from outside; the secured site (TLS router
with the ACL, configs from `tosmnav secure-config`, its endpoint taken from the file) can be reached
from outside, by a client with credentials only."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tests.netns.netns import Net, netns_available

pytestmark = pytest.mark.slow


@pytest.fixture
def net() -> Net:  # type: ignore[misc]
    why = netns_available()
    if why is not None:
        pytest.skip(why)
    n = Net(["a"], subnet="10.233")
    n.up()
    yield n
    n.close()


def _listening(ns: str) -> list[tuple[str, int]]:
    out = subprocess.run(["ip", "netns", "exec", ns, "ss", "-ltnH"], capture_output=True, text=True, timeout=20,
                         check=True).stdout
    socks = []
    for line in out.splitlines():
        local = line.split()[3]
        host, _, port = local.rpartition(":")
        socks.append((host.strip("[]"), int(port)))
    return socks


def _connects(ns: str, host: str, port: int) -> bool:
    code = f"import socket\ns=socket.socket()\ns.settimeout(3)\nprint(s.connect_ex(({host!r}, {port})))"
    out = subprocess.run(["ip", "netns", "exec", ns, sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=20, check=True).stdout.strip()
    return out == "0"


def test_a_default_up_cannot_be_reached_from_another_host(net: Net) -> None:
    host_ip = f"{net.subnet}.1.2"
    up = net.run("a", "up", "-m", "tosmnav", "up", "--services", "knowledge,planner")
    deadline = time.monotonic() + 120
    socks: list[tuple[str, int]] = []
    while time.monotonic() < deadline:  # the router and both services listening
        socks = _listening(net.ns["a"])
        if len(socks) >= 3:
            break
        assert up.popen.poll() is None, "\n".join(up.lines[-20:])
        time.sleep(0.5)
    assert len(socks) >= 3, socks
    assert all(h in ("127.0.0.1", "::1") for h, _ in socks), f"not loopback only: {socks}"
    for _h, port in socks:
        assert not _connects(net.router_ns, host_ip, port), f"port {port} reachable from another host"
    # the probe can see a reachable port: a listener on every interface is reached
    probe = net.run("a", "probe", "-c", "import socket,time\ns=socket.socket()\ns.bind(('0.0.0.0', 7999))\n"
                                        "s.listen()\nprint('{\"ready\": 1}', flush=True)\ntime.sleep(60)")
    probe.expect(lambda e: e.get("ready") == 1, 30)
    assert _connects(net.router_ns, host_ip, 7999)
    assert up.stop(30) == 0


_CLIENT = textwrap.dedent("""\
    import json, sys, threading, zenoh
    conf = zenoh.Config.from_file(sys.argv[1])
    conf.insert_json5("connect/exit_on_failure", "true")
    conf.insert_json5("connect/timeout_ms", "15000")
    if sys.argv[2] == "nocert":  # trusts the site's CA but shows no certificate of its own
        conf.insert_json5("transport/link/tls", json.dumps({"root_ca_certificate": sys.argv[3]}))
    try:
        with zenoh.open(conf) as s:
            up = threading.Event()  # the knowledge service's liveliness token: it answers from then on
            sub = s.liveliness().declare_subscriber("tosm/alive/knowledge/*", lambda _t: up.set(), history=True)
            up.wait(90)
            sub.undeclare()
            q = "SELECT (COUNT(*) AS ?n) WHERE { ?r a <https://w3id.org/tosmnav/tosm#Robot> }"
            for _ in range(60):
                rs = list(s.get("tosm/knowledge/sparql", payload=q.encode(), timeout=5))
                if rs and rs[0].ok is not None:
                    n = json.loads(rs[0].ok.payload.to_bytes())["results"]["bindings"][0]["n"]["value"]
                    print(json.dumps({"robots": int(n)}), flush=True)
                    break
    except zenoh.ZError as exc:
        print(json.dumps({"refused": str(exc)[:200]}), flush=True)
    """)


def test_the_secured_site_is_reached_from_another_host_with_credentials_only(net: Net, tmp_path: Path) -> None:
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed")
    from tosmnav.cmd_deploy import write_secure_configs
    from tosmnav.deploy.certs import make_certs

    host_ip = f"{net.subnet}.1.2"
    certs = make_certs(tmp_path / "certs", router_sans=(f"IP:{host_ip}", "IP:127.0.0.1"))
    confs = tmp_path / "zenoh"
    write_secure_configs(certs.directory, confs, auth="mtls", listen=["tls/0.0.0.0:7447"],
                         connect=[f"tls/{host_ip}:7447"])
    local = tmp_path / "zenoh-local"  # the services on the router's host reach it on loopback
    write_secure_configs(certs.directory, local, auth="mtls", listen=["tls/0.0.0.0:7447"],
                         connect=["tls/127.0.0.1:7447"])
    router = net.run("a", "router", "-m", "tosmnav", "router", "--config", str(confs / "router.json5"))
    knowledge = net.run("a", "knowledge", "-m", "tosmnav", "knowledge", "--config", str(local / "knowledge.json5"))
    script = tmp_path / "client.py"
    script.write_text(_CLIENT)
    reader = net.run(None, "reader", str(script), str(confs / "reader.json5"), "cert", str(certs.ca))
    ok = reader.expect(lambda e: "robots" in e or "refused" in e, 120)
    assert ok == {"robots": 4}, (ok, router.lines[-10:], knowledge.lines[-10:])
    stranger = net.run(None, "stranger", str(script), str(confs / "reader.json5"), "nocert", str(certs.ca))
    no = stranger.expect(lambda e: "robots" in e or "refused" in e, 60)
    assert "refused" in no, no
    assert knowledge.stop(30) == 0 and router.stop(30) == 0
