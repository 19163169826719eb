"""Real-time pacing of simulated robots: simulated seconds track the wall clock times the speed-up.

Sleeping `dt / speedup` after each simulated step lets the work between steps (sensing, progress
reports, events on the bus) add to every step, so a loaded machine ran the robots slower than
the speed-up (the fleet run measured x0.84 of it) while the dispatcher's and the reservation
service's clocks, which read the wall clock, ran at full speed: every task then took longer on
their clock than its plan said. `Pacer` sleeps until the step's due time instead (a deadline
per robot thread), so that work is absorbed by the next sleep. A pause longer than `slack` wall
seconds (the robot stood idle between tasks or waited for a reservation, and its clock was
moved on by `idle`) starts a new deadline: a robot never rushes to make up time it did not run.
Clock and sleep are injected (tests pass fakes).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

__all__ = ["Pacer"]


class Pacer:
    def __init__(self, speedup: float, *, slack: float = 0.5, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not speedup > 0:
            raise ValueError(f"a pacer needs a speed-up > 0, got {speedup}")
        self.speedup, self.slack, self.clock, self.sleep = speedup, slack, clock, sleep
        self._local = threading.local()  # each robot's thread keeps its own deadline

    def __call__(self, dt: float) -> None:
        """One simulated step of `dt` seconds was taken: wait until the wall clock is due for it."""
        now = self.clock()
        due: float | None = getattr(self._local, "due", None)
        if due is None or now - due > self.slack:  # first step, or after a pause: a new deadline
            due = now
        due += dt / self.speedup
        self._local.due = due
        if due > now:
            self.sleep(due - now)
