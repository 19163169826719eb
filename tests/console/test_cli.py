"""`tosmnav console`'s flags: a bad address or a port in use is one line on stderr and exit 2;
`tosmnav up` takes 127.0.0.1:8080 for it, or a free port when that one is taken."""

from __future__ import annotations

import socket
import subprocess
import sys

from services.common.zconfig import free_port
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
