"""`patch(old, diff(old, new)) == new` for databases whose records are sorted by name, whatever
changed: records edited (kept objects shared, as the knowledge service keeps them), added, removed."""

from __future__ import annotations

import dataclasses

from hypothesis import given
from hypothesis import strategies as st

from schemas import OnDemandDatabase, PlaceInfo
from schemas.ondemand import diff, patch

names = st.lists(st.text(alphabet="abcdefgh", min_size=1, max_size=4), min_size=0, max_size=25, unique=True)


def _db(places: list[PlaceInfo], revision: int) -> OnDemandDatabase:
    return OnDemandDatabase(robot="r1", robot_classes=("Robot",), velocity=1.0, revision=revision,
                            places=tuple(sorted(places, key=lambda p: p.name)))


@given(names, st.data())
def test_patch_of_diff_is_the_new_database(base: list[str], data: st.DataObject) -> None:
    old_places = [PlaceInfo(name=n, classes=("Corridor",), is_leaf=True) for n in base]
    old = _db(old_places, 1)
    kept = [p for p in old.places if not data.draw(st.booleans(), label=f"drop {p.name}")]
    edited = [dataclasses.replace(p, blocked=True) if data.draw(st.booleans(), label=f"edit {p.name}") else p
              for p in kept]  # unedited records stay the same objects
    extra = data.draw(st.lists(st.text(alphabet="ijkl", min_size=1, max_size=3), unique=True, max_size=5))
    new = _db(edited + [PlaceInfo(name=n, classes=("Room",), is_leaf=True) for n in extra], 2)
    delta = diff(old, new)
    assert patch(old, delta) == new
    # only what changed travels: the edited records and the new ones, and the names that went
    assert len(delta.places) == sum(1 for p in edited if p.blocked) + len(extra)
    assert set(delta.removed_places) == {p.name for p in old.places} - {p.name for p in new.places}
    same = diff(new, new)
    assert same.places == () and same.removed_places == () and patch(new, dataclasses.replace(same, base_revision=2)) == new
