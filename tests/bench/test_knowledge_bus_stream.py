"""The knowledge bus bench's update stream: doors, leaf places, and perception's box in turn."""

from __future__ import annotations

from bench.knowledge_bus import _Load
from schemas import ChangeKind


def _load() -> _Load:
    load = object.__new__(_Load)  # the stream alone: no service to name the map from
    load.doors, load.leaves = ["door1", "door2"], ["room1", "room2"]
    load.spots = [("room1", (1.0, 2.0)), ("room2", (5.0, 6.0))]
    load._box, load._boxes, load._door_state, load._blocked, load._i = None, 0, {}, set(), 0
    load._run = "r1"
    return load


def test_every_fifth_update_adds_moves_or_removes_a_box_in_turn() -> None:
    load = _load()
    changes = [load.next_update().changes[0] for _ in range(30)]
    boxes = [c for i, c in enumerate(changes) if i % 5 == 2]
    assert [c.kind for c in boxes] == [ChangeKind.OBJECT_ADDED, ChangeKind.OBJECT_MOVED, ChangeKind.OBJECT_REMOVED] * 2
    # a new name after each removal, named by the run (a store an earlier run used may hold its boxes)
    assert [c.subject for c in boxes] == ["benchbox_r1_1"] * 3 + ["benchbox_r1_2"] * 3
    assert boxes[0].place != boxes[1].place and boxes[1].x is not None  # moved to another leaf, with a position
    others = {c.kind for i, c in enumerate(changes) if i % 5 != 2}
    assert others == {ChangeKind.DOOR_STATE, ChangeKind.PLACE_BLOCKED, ChangeKind.PLACE_CLEARED}
