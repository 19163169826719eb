"""Plan latencies the dispatcher saw: each plan's round trip over the bus (queueing at the planner
replicas included) and the planner's own time for it (`PlanReply.timings_ms`), summarised as
percentiles when the dispatcher stops, so that a fleet run can say what planning cost it."""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

__all__ = ["PlanLatency", "percentile"]


def percentile(xs: list[float], q: float) -> float:
    """The nearest-rank q-th percentile (0 < q <= 100) of `xs`; 0.0 for none."""
    if not xs:
        return 0.0
    s = sorted(xs)
    k = max(0, min(len(s) - 1, -(-len(s) * q // 100) - 1))
    return s[int(k)]


@dataclass
class PlanLatency:
    """Thread-safe: plans are asked from the submit handlers and the worker at once. Keeps at most
    `cap` samples of each (the first ones): a long-running dispatcher does not grow without end."""

    cap: int = 200_000
    round_trip_s: list[float] = field(default_factory=list)
    planner_s: list[float] = field(default_factory=list)
    failed: int = 0
    errors: Counter[str] = field(default_factory=Counter)  # why plans failed (the first words), by count
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def record(self, seconds: float, planner_ms: dict[str, float] | None, error: str = "") -> None:
        """One plan's round trip, the planner's timings from its reply, or why no reply came."""
        with self._lock:
            if error:
                self.failed += 1
                self.errors[error[:80]] += 1
            if len(self.round_trip_s) < self.cap:
                self.round_trip_s.append(seconds)
            if planner_ms is not None and len(self.planner_s) < self.cap:
                self.planner_s.append(sum(planner_ms.values()) / 1e3)

    def summary(self) -> dict[str, Any]:
        """Counts and p50/p99/max in ms of the round trips and of the planner's own time, and the
        three commonest reasons of failed plans."""
        with self._lock:
            rt, pl = list(self.round_trip_s), list(self.planner_s)
            out: dict[str, Any] = {"plans": len(rt), "failed": self.failed,
                                   "errors": dict(self.errors.most_common(3))}
        for name, xs in (("round_trip", rt), ("planner", pl)):
            for q in (50, 99):
                out[f"{name}_p{q}_ms"] = round(percentile(xs, q) * 1e3, 2)
            out[f"{name}_max_ms"] = round(max(xs, default=0.0) * 1e3, 2)
        return out
