"""tosmnav.processes, the one starter: named children, their output when they die, stopping by pid
(SIGKILL for one that ignores SIGINT), and waiting on liveliness with a deadline."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from schemas import ErrorCode, Keys, TosmError
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings, free_endpoint
from tosmnav.processes import ProcessGroup, ServicesNotUp, reap, wait_for_services


def test_a_group_starts_names_and_stops_its_children(tmp_path: Path) -> None:
    ep = free_endpoint()
    ns = "t_procs"
    with ProcessGroup(log_dir=tmp_path) as group:
        group.spawn("router", "router", "--listen", ep, "--namespace", ns)
        group.spawn("planner", "planner", "--mode", "peer", "--connect", ep, "--namespace", ns)
        group.spawn("planner", "planner", "--mode", "peer", "--connect", ep, "--namespace", ns)
        assert group.check_alive() == ["planner", "planner2", "router"]
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            seen = wait_for_services(s, Keys(ns), {"planner": 2, "router": 1}, 120.0, group.check_alive)
        assert {"planner", "router"} <= set(seen)
        codes = group.stop()
    assert codes == {"planner": 0, "planner2": 0, "router": 0}
    assert list(codes)[-1] == "router"  # the router stops after the services
    assert (tmp_path / "planner2.log").stat().st_size > 0


def test_a_child_that_dies_is_named_with_its_last_words() -> None:
    group = ProcessGroup()
    proc = group.spawn("knowledge", "knowledge", "--site", "no-such-site")
    proc.wait(120)
    with pytest.raises(TosmError) as err:
        group.check_alive()
    assert err.value.code is ErrorCode.UNAVAILABLE
    assert f"knowledge exited with code {proc.returncode}" in err.value.message
    assert "no-such-site" in err.value.message
    assert group.stop() == {"knowledge": proc.returncode}


def test_waiting_for_a_service_that_never_comes_times_out_naming_it() -> None:
    ep = free_endpoint()
    with open_session(ZenohSettings(mode="peer", listen=(ep,))) as s, pytest.raises(ServicesNotUp) as err:
        wait_for_services(s, Keys("t_procs_none"), ["planner"], 0.5)
    assert isinstance(err.value, TimeoutError) and err.value.code is ErrorCode.TIMEOUT
    assert "services not up after" in err.value.message and "planner" in err.value.message


def test_a_child_that_ignores_sigint_is_killed_after_the_timeout() -> None:
    ready = "import signal; signal.signal(signal.SIGINT, signal.SIG_IGN); print('up', flush=True); signal.pause()"
    proc = subprocess.Popen([sys.executable, "-c", ready], stdout=subprocess.PIPE)
    assert proc.stdout is not None and proc.stdout.readline() == b"up\n"
    proc.send_signal(2)
    code, _out = reap(proc, 0.5, "stubborn")
    assert code == -signal.SIGUSR1  # asked for its stacks, which a plain process takes as the end


def test_a_stuck_service_prints_every_threads_stack_before_it_is_killed() -> None:
    stuck = ("import sys, threading, time\n"
             f"sys.path.insert(0, {str(Path(__file__).resolve().parents[2])!r})\n"
             "from services.common.lifecycle import install_stop_signals\n"
             "install_stop_signals(threading.Event())  # SIGINT sets an event nobody looks at\n"
             "print('up', flush=True)\n"
             "def stuck_here(): time.sleep(3600)\n"
             "stuck_here()\n")
    proc = subprocess.Popen([sys.executable, "-c", stuck], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    assert proc.stdout is not None and proc.stdout.readline() == b"up\n"
    proc.send_signal(signal.SIGINT)
    code, out = reap(proc, 0.5, "stuck")
    assert code == -signal.SIGKILL
    assert b"in stuck_here" in out, out.decode(errors="replace")
