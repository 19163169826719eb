"""Pacing of simulated robots: the simulated clock tracks the wall clock times the speed-up, the
work between steps included, and a pause does not make a robot rush."""

from __future__ import annotations

import threading

import pytest

from services.robot_gateway.pacing import Pacer


class _Wall:
    """A fake wall clock: `work` is time spent between steps, `sleep` what the pacer waits."""

    def __init__(self) -> None:
        self.t = 100.0
        self.slept: list[float] = []

    def clock(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.t += s

    def work(self, s: float) -> None:
        self.t += s


def test_work_between_steps_is_absorbed_by_the_next_sleep() -> None:
    wall = _Wall()
    pace = Pacer(100.0, clock=wall.clock, sleep=wall.sleep)
    start = wall.t
    for _ in range(50):  # 2 simulated s per step at x100: 20 ms each, of which 5 ms is work
        wall.work(0.005)
        pace(2.0)
    assert wall.t - start == pytest.approx(50 * 0.02 + 0.005, abs=1e-9)  # 100 simulated s took 1 s (+ first work)
    assert wall.slept[1:] == pytest.approx([0.015] * 49)


def test_a_naive_sleep_would_have_fallen_behind() -> None:
    """What `Pacer` replaces (sleep dt / speed-up after each step): the same 50 steps take 25 % longer."""
    wall = _Wall()
    start = wall.t
    for _ in range(50):
        wall.work(0.005)
        wall.sleep(2.0 / 100.0)
    assert wall.t - start == pytest.approx(1.25)


def test_after_a_pause_a_new_deadline_no_rushing() -> None:
    wall = _Wall()
    pace = Pacer(10.0, slack=0.5, clock=wall.clock, sleep=wall.sleep)
    pace(1.0)
    wall.work(30.0)  # idle between tasks (the robot's clock did not run)
    pace(1.0)
    assert wall.slept == pytest.approx([0.1, 0.1])


def test_a_short_lag_is_made_up() -> None:
    wall = _Wall()
    pace = Pacer(10.0, slack=0.5, clock=wall.clock, sleep=wall.sleep)
    pace(1.0)  # due at +0.1
    wall.work(0.25)  # a slow step: 0.15 s late
    pace(1.0)  # due at +0.2: already past, no sleep
    pace(1.0)  # due at +0.3: still past
    pace(1.0)  # due at +0.4: 0.05 s ahead
    assert wall.slept == pytest.approx([0.1, 0.05])


def test_each_thread_keeps_its_own_deadline() -> None:
    wall = _Wall()
    pace = Pacer(10.0, clock=wall.clock, sleep=wall.sleep)
    pace(5.0)  # this thread is due 0.5 s later
    other: list[float] = []

    def run() -> None:
        before = len(wall.slept)
        pace(1.0)
        other.extend(wall.slept[before:])

    t = threading.Thread(target=run)
    t.start()
    t.join()
    assert other == pytest.approx([0.1])  # not 0.6: the other robot's deadline is its own


def test_speedup_must_be_positive() -> None:
    with pytest.raises(ValueError, match="speed-up > 0"):
        Pacer(0.0)
