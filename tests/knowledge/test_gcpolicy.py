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


def test_run_kept_freezes_what_a_kept_request_made_and_collects_nothing_meanwhile() -> None:
    gcpolicy.freeze_loaded()
    before = gc.get_freeze_count()
    with gcpolicy.PauseMeter() as meter:
        kept = gcpolicy.run_kept(lambda: [[i] for i in range(20000)], lambda r: True)
    assert meter.pauses == []  # 20,000 new containers and not one collection
    assert gc.get_freeze_count() - before >= len(kept)
    assert gc.isenabled()


def test_run_kept_leaves_a_failed_requests_objects_to_the_collector() -> None:
    gcpolicy.freeze_loaded()
    before = gc.get_freeze_count()

    def failed() -> list[object]:
        _Cycle()
        return []

    gcpolicy.run_kept(failed, lambda r: bool(r))
    assert gc.get_freeze_count() == before
    gc.collect()
    assert not any(isinstance(o, _Cycle) for o in gc.get_objects())


def test_run_kept_restores_the_collector_when_the_request_raises() -> None:
    def boom() -> int:
        raise ValueError("x")

    with pytest.raises(ValueError):
        gcpolicy.run_kept(boom, lambda r: True)
    assert gc.isenabled()


def test_an_ondemand_build_leaves_no_cyclic_garbage() -> None:
    """What run_kept relies on: a database build makes nothing only the collector could free."""
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.sites import resolve_site

    core = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    gc.collect()
    for robot in core.robots():
        gc.disable()
        try:
            core.ondemand(robot)
            core.ondemand(robot, assigned_at=9.5)
            assert gc.collect() == 0, robot
        finally:
            gc.enable()


def test_a_pause_in_one_thread_outlasts_a_request_that_ends_in_another() -> None:
    """The reasoner's build beside the writer: an on-demand build (run_kept) and an update's settle
    that end meanwhile turn the collector on and collect nothing; it is on again after the build."""
    import threading

    started, finish, done = threading.Event(), threading.Event(), threading.Event()
    states: dict[str, object] = {}

    def build() -> None:
        with gcpolicy.paused(freeze=True):
            started.set()
            finish.wait(10.0)
            states["during"] = gc.isenabled()
        done.set()

    t = threading.Thread(target=build)
    t.start()
    assert started.wait(10.0)
    with gcpolicy.PauseMeter() as meter:
        gcpolicy.run_kept(lambda: [[i] for i in range(20000)], lambda r: True)
        states["after_request"] = gc.isenabled()
        gcpolicy.settle()
    finish.set()
    assert done.wait(10.0)
    t.join(10.0)
    assert states == {"after_request": False, "during": False}
    assert meter.pauses == []  # neither the request's end nor its settle collected the young objects
    assert gc.isenabled()
