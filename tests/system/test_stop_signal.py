"""The causes of slow or stuck shutdowns: a process-directed SIGINT may be taken by any thread
(zenoh runs many), while Python runs its handler only in the main thread when that thread wakes
up; and a handler that set the stop event could deadlock the main thread it interrupted inside
that event's wait."""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from services.common.lifecycle import STOP_POLL, install_stop_signals, wait_for_stop


@pytest.fixture
def restore_handlers() -> Iterator[None]:
    saved = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    yield
    signal.signal(signal.SIGINT, saved[0])
    signal.signal(signal.SIGTERM, saved[1])
    signal.set_wakeup_fd(-1)


def _asleep_in_wait(main: threading.Thread) -> bool:
    """The main thread's innermost Python frame is Condition.wait and the kernel has it asleep."""
    frame = sys._current_frames().get(main.ident or 0)
    if frame is None or frame.f_code.co_name != "wait" or not frame.f_code.co_filename.endswith("threading.py"):
        return False
    stat = Path(f"/proc/self/task/{main.native_id}/stat").read_text()
    return stat.rsplit(")", 1)[1].split()[0] == "S"


def _signal_from_another_thread_once_main_sleeps(sig: int) -> threading.Thread:
    main = threading.main_thread()

    def fire() -> None:
        while not _asleep_in_wait(main):
            time.sleep(0.001)  # polling another thread's state, not synchronising with it
        signal.pthread_kill(threading.get_ident(), sig)  # this thread takes the signal, not main

    t = threading.Thread(target=fire, daemon=True)
    t.start()
    return t


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads thread states from /proc (Linux)")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_taken_by_another_thread_ends_the_wait(restore_handlers: None, sig: int) -> None:
    stop = threading.Event()
    install_stop_signals(stop)
    firer = _signal_from_another_thread_once_main_sleeps(sig)
    t0 = time.monotonic()
    assert wait_for_stop(stop, timeout=10.0)
    # a bare stop.wait(10) would sleep the full 10 s here: nothing wakes the main thread
    assert time.monotonic() - t0 < 10 * STOP_POLL
    firer.join(1.0)


def test_wait_for_stop_times_out_false() -> None:
    stop = threading.Event()
    t0 = time.monotonic()
    assert wait_for_stop(stop, timeout=0.3) is False
    assert time.monotonic() - t0 >= 0.3


def test_a_stuck_teardown_ends_with_exit_1_and_every_threads_stack() -> None:
    import subprocess

    script = ("import threading\n"
              "from services.common.lifecycle import ShutdownWatchdog\n"
              "w = ShutdownWatchdog('stuck', 0.5)\n"
              "w.arm()\n"
              "threading.Event().wait()  # a join that never returns\n")
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert time.monotonic() - t0 < 30
    assert "Timeout (0:00:00.500000)!" in out.stderr and "in wait" in out.stderr, out.stderr


_WAITER = """
import sys, threading
sys.path.insert(0, sys.argv[1])
from services.common.lifecycle import install_stop_signals
stop = threading.Event()
install_stop_signals(stop)
print("ready", flush=True)
for i in range(int(sys.argv[2])):
    while not stop.wait(1e-5):  # the main thread inside stop.wait() nearly all the time
        pass
    stop.clear()
    print(i, flush=True)
"""


def test_stop_signals_never_deadlock_a_main_thread_inside_stop_wait() -> None:
    """A handler that called stop.set() hung this loop within a few hundred to a few thousand signals (the signal
    landed while Event.wait held the event's lock); each signal must now end one wait."""
    import select
    import subprocess

    rounds = 20000
    root = str(Path(__file__).resolve().parents[2])
    child = subprocess.Popen([sys.executable, "-c", _WAITER, root, str(rounds)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    assert child.stdout is not None and child.stderr is not None
    out = child.stdout

    def line(timeout: float) -> str:
        ready, _, _ = select.select([out], [], [], timeout)
        return out.readline().strip() if ready else ""

    try:
        assert line(60.0) == "ready"
        for i in range(rounds):
            child.send_signal(signal.SIGINT)
            got = line(20.0)  # a hung child shows here; a live one answers in well under 1 ms
            if got != str(i):
                child.send_signal(signal.SIGUSR1)  # every thread's stack, for the failure message
                time.sleep(1.0)
                child.kill()
                pytest.fail(f"signal {i}: the waiting main thread did not wake ({got!r}):\n{child.stderr.read()[-3000:]}")
        assert child.wait(30) == 0
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
