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


@given(names, st.booleans(), st.booleans())
def test_a_delta_leaves_out_the_heads_lists_that_did_not_change(base: list[str], working_changed: bool,
                                                                 blocked_changed: bool) -> None:
    old = dataclasses.replace(_db([], 1), can_working_at=tuple(base), can_not_go_through=("d1",))
    new = dataclasses.replace(old, revision=2, can_working_at=tuple(base) + ("zz",) if working_changed else tuple(base),
                              can_not_go_through=("d1", "d2") if blocked_changed else old.can_not_go_through)
    delta = diff(old, new)
    assert patch(old, delta) == new
    assert ("can_working_at" in delta.kept) is not working_changed
    assert ("can_not_go_through" in delta.kept) is not blocked_changed
    for field in delta.kept:  # what the asker holds is not sent again
        assert getattr(delta.head, field) == ()


def test_a_delta_that_keeps_a_field_it_may_not_is_refused() -> None:
    import pytest

    from schemas import ErrorCode, TosmError

    old = _db([], 1)
    bad = dataclasses.replace(diff(old, dataclasses.replace(old, revision=2)), kept=("velocity",))
    with pytest.raises(TosmError) as exc:
        patch(old, bad)
    assert exc.value.code is ErrorCode.BAD_REQUEST and "velocity" in exc.value.message


@given(st.lists(st.text(alphabet="abcdef", min_size=1, max_size=3), unique=True, max_size=20), st.data())
def test_apply_puts_records_in_their_place_as_a_merge_and_sort_would(base: list[str], data: st.DataObject) -> None:
    """In place in a sorted `old` (the service's), merged and sorted in any other: the same records
    in name order either way, a changed record winning over a removal of its name (and the last of
    two changes of one name winning)."""
    from schemas.ondemand import _apply

    ordered = data.draw(st.booleans(), label="old sorted")
    old = tuple(PlaceInfo(name=n, classes=("Corridor",), is_leaf=True) for n in (sorted(base) if ordered else base))
    removed = tuple(data.draw(st.lists(st.sampled_from(base), unique=True), label="removed")) if base else ()
    changed = tuple(PlaceInfo(name=n, classes=("Room",), is_leaf=True)
                    for n in data.draw(st.lists(st.text(alphabet="abcdefg", min_size=1, max_size=3)), label="changed"))
    want = {p.name: p for p in old if p.name not in set(removed)}
    want.update({p.name: p for p in changed})
    got = _apply(old, changed, removed)
    if not changed and not removed:
        assert got is old  # nothing to do: what the asker holds, as it is
    else:
        assert got == tuple(want[k] for k in sorted(want))


@given(st.lists(st.text(alphabet="abcdef", min_size=1, max_size=3), unique=True, min_size=1, max_size=40), st.data())
def test_records_a_few_apart_equal_a_comparison_by_name(base: list[str], data: st.DataObject) -> None:
    """Records put in and taken out anywhere (up to more than the step-by-step comparison's limit,
    so it gives up too), others edited in place or kept (the same objects): in a database's order
    the comparison that skips the kept runs gives what a comparison of every record by name gives;
    in another, what it gives still makes the new records of the old ones."""
    from schemas.ondemand import _records

    ordered = data.draw(st.booleans(), label="sorted")
    old = tuple(PlaceInfo(name=n, classes=("Corridor",), is_leaf=True) for n in (sorted(base) if ordered else base))
    new_list = [dataclasses.replace(p, blocked=True) if data.draw(st.booleans(), label=f"edit {p.name}") else p
                for p in old if not data.draw(st.integers(0, 3), label=f"take out {p.name}") == 0]
    extra = data.draw(st.lists(st.text(alphabet="abcdefghij", min_size=1, max_size=3), unique=True, max_size=40),
                      label="put in")
    have = {p.name for p in new_list}
    for n in extra:
        if n not in have:
            new_list.insert(data.draw(st.integers(0, len(new_list)), label=f"at {n}"),
                            PlaceInfo(name=n, classes=("Room",), is_leaf=True))
    if ordered:
        new_list.sort(key=lambda p: p.name)
    new = tuple(new_list)
    before = {p.name: p for p in old}
    want_changed = tuple(p for p in new if (q := before.get(p.name)) is not p and q != p)
    want_removed = tuple(sorted(before.keys() - {p.name for p in new}))
    changed, removed = _records(old, new)
    if ordered:
        assert (changed, removed) == (want_changed, want_removed)
    else:  # another order than a database's: a kept record may be sent again, the patch is still right
        got = {p.name: p for p in old if p.name not in set(removed)}
        got.update({p.name: p for p in changed})
        assert got == {p.name: p for p in new} and set(want_changed) <= set(changed)


def test_records_a_few_apart_are_found_without_a_look_at_each() -> None:
    """One record taken out near the start and one put in near the end of many: the kept runs are
    skipped by identity, not read by name (a campus robot's 16k objects, two boxes apart: 4-12 ms
    when every record was compared by name)."""
    from schemas.ondemand import _records

    old = tuple(_Counted(f"o{i:04d}") for i in range(2000))
    new = (*old[:10], *old[11:1990], _Counted("o1989a"), *old[1990:])
    _Counted.reads = 0
    changed, removed = _records(old, new)
    assert [r.name for r in changed] == ["o1989a"] and removed == ("o0010",)
    assert _Counted.reads < 20


@given(st.lists(st.text(alphabet="abcdef", min_size=1, max_size=3), unique=True, max_size=20), st.data())
def test_records_named_and_changed_records_either_side(base: list[str], data: st.DataObject) -> None:
    from schemas.ondemand import changed_records, records_named

    ordered = data.draw(st.booleans(), label="sorted")
    old = tuple(PlaceInfo(name=n, classes=("Corridor",), is_leaf=True) for n in (sorted(base) if ordered else base))
    names = set(data.draw(st.lists(st.text(alphabet="abcdefg", min_size=1, max_size=3)), label="names"))
    got = records_named(old, names)
    assert sorted(got, key=lambda r: r.name) == sorted((r for r in old if r.name in names), key=lambda r: r.name)
    new = tuple(sorted((dataclasses.replace(p, blocked=True) if data.draw(st.booleans(), label=f"edit {p.name}") else p
                        for p in old if not data.draw(st.booleans(), label=f"drop {p.name}")), key=lambda r: r.name))
    came, went = changed_records(tuple(sorted(old, key=lambda r: r.name)), new)
    before, after = {r.name: r for r in old}, {r.name: r for r in new}
    assert {r.name for r in came} == {n for n, r in after.items() if before.get(n) != r}
    assert {r.name for r in went} == {n for n, r in before.items() if after.get(n) != r}
    assert all(before[r.name] is r for r in went)


class _Counted:
    """A record whose name reads are counted: whether a sequence was looked through again."""

    reads = 0

    def __init__(self, name: str) -> None:
        self._name = name

    @property
    def name(self) -> str:
        _Counted.reads += 1
        return self._name


def test_a_sorted_sequence_is_looked_through_once_then_known_by_identity() -> None:
    from schemas.ondemand import _SortedByName

    memo = _SortedByName(size=2)
    a = tuple(_Counted(n) for n in ("a", "b", "c"))
    _Counted.reads = 0
    assert memo.holds(a) and _Counted.reads > 0
    _Counted.reads = 0
    assert memo.holds(a) and _Counted.reads == 0  # known: no name read
    unsorted = tuple(_Counted(n) for n in ("b", "a"))
    twice = tuple(_Counted(n) for n in ("a", "a"))
    assert not memo.holds(unsorted) and not memo.holds(twice)
    _Counted.reads = 0
    assert not memo.holds(unsorted) and _Counted.reads > 0  # an unsorted one is never taken as known
    # the bound: the oldest is let go, then looked through again when asked
    b, c = (tuple(_Counted(n) for n in ("x", f"y{i}")) for i in range(2))
    memo.holds(b)
    memo.holds(c)
    _Counted.reads = 0
    assert memo.holds(a) and _Counted.reads > 0


def test_a_patched_database_is_patched_again_without_a_look_through_its_records() -> None:
    """What `patch` makes is known sorted: the next delta on it puts records in by bisection
    (a campus robot's 27k records: 10-15 ms a patch when each was looked through again)."""
    from schemas.ondemand import _apply

    old = tuple(_Counted(f"p{i:03d}") for i in range(200))
    once = _apply(old, (_Counted("p050x"),), ("p100",))
    assert [r.name for r in once] == sorted(r.name for r in once) and len(once) == 200
    _Counted.reads = 0
    twice = _apply(once, (_Counted("p150x"),), ("p007",))
    assert _Counted.reads < 60  # bisection: about log2(200) reads a change, not 400
    assert [r.name for r in twice] == sorted({*(r.name for r in once), "p150x"} - {"p007"})


def test_a_planner_of_a_hundred_robots_patches_each_without_a_look_through_its_records() -> None:
    """Each robot's places and objects patched in turn: every current sequence stays known."""
    from schemas.ondemand import _BY_NAME, _apply

    held = [tuple(_Counted(f"s{k}_{i:03d}") for i in range(50)) for k in range(200)]  # 100 robots, 2 tables
    for rnd in range(3):
        for k, seq in enumerate(held):
            held[k] = _apply(seq, (_Counted(f"s{k}_{rnd:03d}x"),), ())
    _Counted.reads = 0
    assert all(_BY_NAME.holds(seq) for seq in held) and _Counted.reads == 0


def test_a_patch_lets_go_of_the_sequence_it_was_made_from() -> None:
    """What is held is what the askers hold: the patched-over sequence is not kept alive (a record
    taken out by the patch is freed once the asker drops the old database)."""
    import gc
    import weakref

    from schemas.ondemand import _apply

    gone = _Counted("a001")
    old = (_Counted("a000"), gone, _Counted("a002"))
    ref = weakref.ref(gone)
    new = _apply(old, (), ("a001",))
    del old, gone
    gc.collect()
    assert ref() is None and [r.name for r in new] == ["a000", "a002"]


def test_records_named_keeps_no_sequence_alive() -> None:
    """A planner's model asks for records of its old database, which it lets go right after: the
    check of its order does not hold on to it (27k records a re-plan at x100, 256 kept)."""
    import gc
    import weakref

    from schemas.ondemand import records_named

    rec = _Counted("b001")
    ref = weakref.ref(rec)
    assert records_named((_Counted("b000"), rec, _Counted("b002")), {"b001"}) == (rec,)
    del rec
    gc.collect()
    assert ref() is None
