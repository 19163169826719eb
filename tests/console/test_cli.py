"""`tosmnav console`'s flags: a bad address or a port in use is one line on stderr and exit 2;
`tosmnav up` takes 127.0.0.1:8080 for it, or a free port when that one is taken."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings, free_port
from tosmnav.commands import console_address


def _console(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tosmnav", "console", "--connect", f"tcp/127.0.0.1:{free_port()}",
                           *argv], capture_output=True, text=True, timeout=120)


def test_bad_flags_are_one_line_and_exit_2() -> None:
    bad = _console("--http", "localhost")
    assert bad.returncode == 2 and bad.stderr.strip() == (
        "tosmnav console: bad_request: --http 'localhost': give HOST:PORT, e.g. 127.0.0.1:8080")
    weak = _console("--auth", "reader:short")
    assert weak.returncode == 2 and "at least 16 characters" in weak.stderr and len(weak.stderr.splitlines()) == 1
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        busy = _console("--http", f"127.0.0.1:{port}")
    assert busy.returncode == 2 and f"cannot listen on 127.0.0.1:{port}" in busy.stderr, busy.stderr


def test_up_takes_another_port_when_the_console_port_is_taken() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        other = console_address(f"127.0.0.1:{port}")
        assert other.startswith("127.0.0.1:") and other != f"127.0.0.1:{port}"
    free = free_port()
    assert console_address(f"127.0.0.1:{free}") == f"127.0.0.1:{free}"


def test_https_with_a_site_certificate(site: Any, tmp_path: Path) -> None:
    """With `tosmnav certs`' router certificate the console answers HTTPS, checked against the site CA."""
    import shutil
    import ssl

    import httpx
    import pytest

    from tests.console.conftest import _wait_consoles
    from tests.system.procs import spawn, stop
    from tosmnav.deploy.certs import make_certs

    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed")
    certs = make_certs(tmp_path / "certs", identities=("admin",))
    port = free_port()
    proc = spawn("console", "--connect", site.endpoint, "--namespace", site.keys.namespace,
                 "--http", f"127.0.0.1:{port}", "--tls-cert", str(certs.cert("router")),
                 "--tls-key", str(certs.key("router")))
    try:
        with open_session(ZenohSettings(connect=(site.endpoint,))) as s:
            _wait_consoles(s, site.keys, 3, lambda: _alive(proc))
        r = httpx.get(f"https://127.0.0.1:{port}/api/places", params={"robot": "kirobot1"}, verify=ssl.create_default_context(cafile=str(certs.ca)), timeout=60)
        assert r.status_code == 200 and "corridor32" in r.json()["goals"]
        with pytest.raises(httpx.ConnectError):
            httpx.get(f"https://127.0.0.1:{port}/api/robots", timeout=30)  # not the system's CAs
    finally:
        code, out = stop(proc)
    assert code == 0, out[-2000:]
    half = _console("--tls-cert", str(certs.cert("router")))
    assert half.returncode == 2 and "together" in half.stderr


def _alive(proc: subprocess.Popen[bytes]) -> None:
    assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
