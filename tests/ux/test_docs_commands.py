"""Every command README.md, docs/*.md and deploy/README.md name exists, and the ones a reader can
run here work: services start and stop on SIGINT with exit 0, clients answer against a site this
test starts, offline commands do their job. What cannot run here is said below, with the test
that covers it instead. Placeholders a reader fills in (FILE, NAME, /etc/tosmnav, ports) are made
concrete; optional parts in [brackets] are left out."""

from __future__ import annotations

import argparse
import importlib.util
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import wait_alive
from tests.ux.docs_commands import ROOT, DocCommand, doc_commands
from tosmnav import processes
from tosmnav.cli import build_parser

COMMANDS = doc_commands()
SERVICES = ("router", "knowledge", "planner", "gateway", "perception", "console")
# named in the docs but not run by this test, and why
NOT_RUN = {
    "demo": "the main job itself (minutes; ./run demo, python -m tosmnav.soak)",
    "bench": "every benchmark (minutes to hours; ./run bench --quick in CI)",
    "--config": "a client of the secured site of deploy/README.md (tests/deploy/test_security.py)",
}


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _run_targets() -> set[str]:
    return set(re.findall(r"^\s+(\w+)\)", (ROOT / "run").read_text(), flags=re.M))


def test_the_docs_name_commands_at_all() -> None:
    programs = {c.argv[0] for c in COMMANDS}
    assert programs >= {"tosmnav", "./run", "python"}
    assert len([c for c in COMMANDS if c.argv[0] == "tosmnav"]) > 30


@pytest.mark.parametrize("cmd", COMMANDS, ids=str)
def test_every_documented_command_exists(cmd: DocCommand) -> None:
    """The command and each of its flags exist (an inline mention may leave required ones out)."""
    if cmd.argv[0] == "./run":
        assert cmd.argv[1] in _run_targets() - {"help"}, f"{cmd}: ./run has no {cmd.argv[1]}"
        return
    if cmd.argv[0] == "python":
        assert importlib.util.find_spec(cmd.argv[2]) is not None, f"{cmd}: no module {cmd.argv[2]}"
        return
    sub = _subparsers()
    assert cmd.argv[1] in sub or cmd.argv[1] == "--help", f"{cmd}: tosmnav has no command {cmd.argv[1]}"
    if cmd.argv[1] == "--help":
        return
    flags = {o for a in sub[cmd.argv[1]]._actions for o in a.option_strings}
    for w in cmd.argv[2:]:
        if w.startswith("--"):
            assert w.split("=")[0] in flags, f"{cmd}: tosmnav {cmd.argv[1]} has no flag {w}"


# ---------------------------------------------------------------------------------------- running them


def _concrete(argv: tuple[str, ...], tmp: Path, ep: str, layout: Path) -> list[str]:
    """A reader's placeholders made concrete for this machine and this test's ports."""
    out: list[str] = []
    for i, w in enumerate(argv[1:]):
        prev = argv[i] if i else ""
        if prev == "--listen" or prev == "--connect":
            w = ep
        elif prev == "--layout":
            w = str(layout)
        elif prev == "--host" and w in ("NAME", "server", "robot1"):
            w = "all"
        elif prev in ("--http", "--foxglove"):  # the console's ports: free ones, not the documented defaults
            w = f"127.0.0.1:{free_port()}" if prev == "--http" else str(free_port())
        elif prev == "--out" and w == "docs/img":
            w = str(tmp / "img")
        elif w == "FILE.mcap":
            w = str(tmp / "doc.mcap")
        w = w.replace("/etc/tosmnav", str(tmp / "etc"))
        out.append(w)
    return out


def _layout(tmp: Path, ep: str) -> Path:
    text = (ROOT / "deploy/layouts/one-host.toml").read_text().replace("tcp/127.0.0.1:7447", ep)
    path = tmp / "one-host.toml"
    path.write_text(text.replace("/var/lib/tosmnav", str(tmp / "var")))
    return path


def _spawn(tmp: Path, name: str, argv: list[str]) -> subprocess.Popen[bytes]:
    with open(tmp / f"{name}.log", "ab") as log:
        return processes.spawn(*argv, out=log)


def _stop(proc: subprocess.Popen[bytes], timeout: float = 30.0) -> int:
    processes.interrupt(proc)
    return processes.reap(proc, timeout)[0]


def _cli(argv: list[str], timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tosmnav", *argv], capture_output=True, text=True, timeout=timeout)


def _tosmnav(pred: object) -> Iterator[DocCommand]:
    seen: set[tuple[str, ...]] = set()
    for c in COMMANDS:
        if c.argv[0] == "tosmnav" and c.argv not in seen and pred(c):  # type: ignore[operator]
            seen.add(c.argv)
            yield c


SERVICE_CMDS = list(_tosmnav(lambda c: c.argv[1] in SERVICES))


@pytest.mark.parametrize("cmd", SERVICE_CMDS, ids=str)
def test_documented_services_start_and_stop(cmd: DocCommand, tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    argv = _concrete(cmd.argv, tmp_path, ep, _layout(tmp_path, ep))
    name = argv[0]
    router = None if name == "router" else _spawn(tmp_path, "router", ["router", "--listen", ep])
    if name == "router" and "--listen" not in argv:
        argv += ["--listen", ep]
    if name != "router" and "--connect" not in argv:
        argv += ["--connect", ep]
    if name == "console" and "--http" not in argv:  # not the documented default port: tests run side by side
        argv += ["--http", f"127.0.0.1:{free_port()}"]
    proc = _spawn(tmp_path, name, argv)
    others: list[subprocess.Popen[bytes]] = []
    replica = name == "knowledge" and "--replica" in argv  # a read replica follows a primary
    try:
        if name in ("gateway", "perception") or replica:  # they ask the knowledge service for the map
            others.append(_spawn(tmp_path, "primary" if replica else "knowledge", ["knowledge", "--connect", ep]))
        with open_session(ZenohSettings(connect=(ep,))) as s:
            wait_alive(s, Keys(), "knowledge-replica" if replica else name, timeout=180, proc=proc)
    finally:
        code = _stop(proc)
        for p in [*others, *([router] if router else [])]:
            _stop(p)
    assert code == 0, (tmp_path / f"{name}.log").read_text()[-3000:]


def test_documented_whole_sites_start_and_stop(tmp_path: Path) -> None:
    """`tosmnav up` and `tosmnav site --layout FILE --host NAME` (the shipped one-host layout)."""
    cmds = list(_tosmnav(lambda c: c.argv[1] in ("up", "site") and "--print" not in c.argv
                         and c.argv[-1] != "--layout"))
    assert {c.argv[1] for c in cmds} == {"up", "site"}
    for c in cmds:
        ep = f"tcp/127.0.0.1:{free_port()}"
        argv = _concrete(c.argv, tmp_path, ep, _layout(tmp_path, ep))
        if argv[0] == "up":
            argv += ["--listen", ep]
        proc = _spawn(tmp_path, argv[0], argv)
        try:
            with open_session(ZenohSettings(connect=(ep,))) as s:
                for svc in ("knowledge", "planner", "gateway"):
                    wait_alive(s, Keys(), svc, timeout=180, proc=proc)
        finally:
            code = _stop(proc, timeout=60)
        assert code == 0, f"{c}: " + (tmp_path / f"{argv[0]}.log").read_text()[-3000:]


CLIENTS = ("status", "robots", "places", "plan", "run", "sparql", "record", "replay", "info")


def test_documented_clients_work_against_a_site(tmp_path: Path) -> None:
    """Against `tosmnav up`, in the docs' order; the recorder runs from the site's start, so that
    the recording it makes replays and checks."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    up = _spawn(tmp_path, "up", ["up", "--listen", ep])
    record = replays = None
    cmds = [c for c in _tosmnav(lambda c: c.argv[1] in CLIENTS and "--config" not in c.argv)]
    runnable = [c for c in cmds if _cli_complete(c)]
    try:
        with open_session(ZenohSettings(connect=(ep,))) as s:
            for svc in ("knowledge", "planner", "gateway", "perception"):
                wait_alive(s, Keys(), svc, timeout=180, proc=up)
        recs = [c for c in runnable if c.argv[1] == "record"]
        assert recs, "the docs name tosmnav record FILE.mcap"
        record = _spawn(tmp_path, "record", [*_concrete(recs[0].argv, tmp_path, ep, tmp_path), "--connect", ep])
        _wait_text(tmp_path / "record.log", "recording ", record)
        for c in runnable:
            if c.argv[1] in ("record", "replay", "info"):
                continue
            out = _cli([*_concrete(c.argv, tmp_path, ep, tmp_path), "--connect", ep])
            assert out.returncode == 0, f"{c}:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
            assert out.stdout.strip(), f"{c} printed nothing"
        assert _stop(record) == 0
        record = None
        for c in [c for c in runnable if c.argv[1] == "info"]:  # the recording just made
            out = _cli(_concrete(c.argv, tmp_path, ep, tmp_path))
            assert out.returncode == 0 and "messages over" in out.stdout, f"{c}:\n{out.stderr[-2000:]}"
        replays = [c for c in runnable if c.argv[1] == "replay"]
        assert {("--check" in c.argv) for c in replays} == {True, False}
        for c in replays:
            argv = _concrete(c.argv, tmp_path, ep, tmp_path)
            out = _cli(argv + ([] if "--check" in argv else ["--fast", "--connect", ep]))
            assert out.returncode == 0, f"{c}:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    finally:
        if record is not None:
            _stop(record)
        code = _stop(up, timeout=60)
    assert code == 0


def _cli_complete(c: DocCommand) -> bool:
    """A full command, not a mention of one (`tosmnav plan` in a sentence)."""
    try:
        _subparsers()[c.argv[1]].parse_args(list(c.argv[2:]))
    except SystemExit:
        return False
    return True


def _wait_text(path: Path, text: str, proc: subprocess.Popen[bytes], timeout: float = 60.0) -> None:
    import time

    deadline = time.monotonic() + timeout
    while text not in path.read_text(errors="replace"):
        assert proc.poll() is None, path.read_text()[-2000:]
        assert time.monotonic() < deadline, f"no {text!r} in {path}"
        time.sleep(0.1)  # polling a log file's content; there is no event to wait on


def test_documented_offline_commands_work(tmp_path: Path) -> None:
    """render, and deploy/README.md's certificates and secure configs, in its order."""
    ran = set()
    for c in _tosmnav(lambda c: c.argv[1] in ("render", "certs", "secure-config") and _cli_complete(c)):
        if c.argv[1] in ("certs", "secure-config") and shutil.which("openssl") is None:
            pytest.skip("openssl is not installed")
        out = _cli(_concrete(c.argv, tmp_path, "tcp/127.0.0.1:1", tmp_path))
        assert out.returncode == 0, f"{c}:\n{out.stderr[-2000:]}"
        ran.add(c.argv[1])
    assert ran == {"render", "certs", "secure-config"}
    assert list((tmp_path / "img").glob("*.png"))
    assert (tmp_path / "etc" / "zenoh" / "router.json5").exists()


def test_what_is_not_run_is_only_what_is_listed() -> None:
    skipped = [c for c in _tosmnav(lambda c: True)
               if c.argv[1] in NOT_RUN or "--config" in c.argv]
    assert {c.argv[1] if c.argv[1] in NOT_RUN else "--config" for c in skipped} <= set(NOT_RUN)
