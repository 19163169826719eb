"""The dispatcher's plan latencies: percentiles by nearest rank, failures counted, samples capped."""

from __future__ import annotations

import pytest

from services.dispatcher.latency import PlanLatency, percentile


def test_percentile_is_the_nearest_rank() -> None:
    xs = [float(i) for i in range(1, 101)]  # 1..100
    assert percentile(xs, 50) == 50.0
    assert percentile(xs, 99) == 99.0
    assert percentile(xs, 100) == 100.0
    assert percentile([3.0, 1.0, 2.0], 50) == 2.0
    assert percentile([], 99) == 0.0


def test_summary_gives_round_trips_and_the_planners_own_time_in_ms() -> None:
    lat = PlanLatency()
    for i in range(100):
        lat.record(0.001 * (i + 1), {"query": 0.5 * (i + 1), "planning": 0.25 * (i + 1)})
    lat.record(2.0, None, "the planner timed out")  # a plan that timed out: a round trip, no planner time
    s = lat.summary()
    assert s["plans"] == 101 and s["failed"] == 1 and s["errors"] == {"the planner timed out": 1}
    assert s["round_trip_p50_ms"] == pytest.approx(51.0)
    assert s["round_trip_max_ms"] == pytest.approx(2000.0)
    assert s["planner_p50_ms"] == pytest.approx(0.75 * 50)
    assert s["planner_p99_ms"] == pytest.approx(0.75 * 99)


def test_samples_are_capped() -> None:
    lat = PlanLatency(cap=3)
    for _ in range(10):
        lat.record(0.01, {"planning": 1.0})
    assert len(lat.round_trip_s) == 3 and len(lat.planner_s) == 3
