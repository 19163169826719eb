"""The collector policy: what is loaded is frozen, a request's survivors too, its garbage is not."""

from __future__ import annotations

import gc
from collections.abc import Iterator

import pytest

from services.knowledge import gcpolicy


@pytest.fixture(autouse=True)
def _unfrozen() -> Iterator[None]:
    gc.unfreeze()
    yield
    gc.unfreeze()


class _Cycle:
    def __init__(self) -> None:
        self.me = self


def test_freeze_loaded_moves_live_objects_out_of_the_generations() -> None:
    kept = [[i] for i in range(5000)]
    gcpolicy.freeze_loaded()
    assert gc.get_freeze_count() >= len(kept)
    assert all(not any(x is y for y in gc.get_objects()) for x in kept[:3])


def test_settle_freezes_survivors_and_collects_young_garbage() -> None:
    gcpolicy.freeze_loaded()
    before = gc.get_freeze_count()
    kept = [[i] for i in range(3000)]
    _Cycle()  # garbage only the cycle collector can free
    gcpolicy.settle()
    assert gc.get_freeze_count() - before >= len(kept)
    assert not any(isinstance(o, _Cycle) for o in gc.get_objects())
    gc.unfreeze()
    assert not any(isinstance(o, _Cycle) for o in gc.get_objects())  # freed, not frozen


def test_pause_meter_records_each_collection_by_generation() -> None:
    ticks = iter(range(100))
    with gcpolicy.PauseMeter(clock=lambda: float(next(ticks))) as meter:
        gc.collect(0)
        gc.collect(2)
    assert [g for g, _ms in meter.pauses] == [0, 2]
    assert meter.longest_ms() == 1000.0


def test_pause_stats_keep_counts_the_longest_and_the_long_pauses_to_log() -> None:
    walls = iter(float(i) for i in range(1000, 2000))
    ticks = iter([0.0, 0.005, 1.0, 1.030, 2.0, 2.001])  # pauses of 5, 30 and 1 ms
    cpu = iter([0.0, 0.004, 0.0, 0.010, 0.0, 0.001])
    stats = gcpolicy.PauseStats(report_ms=20.0, clock=lambda: next(ticks), cpu_clock=lambda: next(cpu),
                                wall=lambda: next(walls)).install()
    try:
        gc.collect(0)
        gc.collect(2)
        gc.collect(1)
    finally:
        stats.remove()
    assert stats.count == 3 and stats.gen2 == 1
    assert stats.longest_ms == pytest.approx(30.0) and stats.longest_cpu_ms == pytest.approx(10.0)
    long_ = stats.take_long()
    assert [(g, round(ms, 6), round(cpu_ms, 6)) for g, ms, cpu_ms, _at in long_] == [(2, 30.0, 10.0)]
    assert long_[0][3] == 1000.0
    assert stats.take_long() == []  # taken once
    assert stats.summary()["full_collections"] == 1
    gc.collect(0)
    assert stats.count == 3  # removed: no longer counting
