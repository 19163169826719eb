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
