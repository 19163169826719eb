"""The `tosmnav knowledge --sparql-*` flags reach the service; out-of-range ones stop it with a reason."""

from __future__ import annotations

import subprocess
import sys

import zenoh

from schemas import ErrorCode, ErrorReply, Keys, decode
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import spawn, stop, wait_alive

KEYS = Keys("tosm")


def test_flags_set_the_limits() -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    proc = spawn("knowledge", "--listen", ep, "--site", "paper", "--sparql-max-depth", "5", "--sparql-readers", "1",
                 "--sparql-max-result-bytes", "2000")
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, KEYS, "knowledge", proc=proc)
            enc = zenoh.Encoding("application/sparql-query")
            deep = b"SELECT * WHERE { { { { { { ?s ?p ?o } } } } } }"
            (r,) = list(s.get(KEYS.sparql, payload=deep, encoding=enc, timeout=20))
            err = decode(r.err.payload.to_bytes(), ErrorReply)
            assert err.code is ErrorCode.TOO_LARGE and "6 deep; the limit is 5" in err.message
            (r,) = list(s.get(KEYS.sparql, payload=b"SELECT * WHERE { ?s ?p ?o }", encoding=enc, timeout=20))
            err = decode(r.err.payload.to_bytes(), ErrorReply)
            assert err.code is ErrorCode.TOO_LARGE and "exceeds 2000 bytes" in err.message
            (r,) = list(s.get(KEYS.sparql, payload=b"ASK { ?s ?p ?o }", encoding=enc, timeout=20))
            assert r.ok is not None
    finally:
        code, out = stop(proc)
    assert code == 0, out[-2000:]


def test_out_of_range_flags_stop_the_service_with_a_reason() -> None:
    for flags in (("--sparql-readers", "0"), ("--sparql-timeout", "0")):
        done = subprocess.run([sys.executable, "-m", "tosmnav", "knowledge", "--site", "paper", *flags],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode != 0
        assert f"{flags[0]} must be" in done.stderr + done.stdout, done.stderr[-1000:]
