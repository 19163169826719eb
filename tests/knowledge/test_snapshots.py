"""The primary's snapshot pages for read replicas (services/knowledge/snapshots.py): slices at line
ends, one snapshot per cursor, pages asked again after a lost reply, clear errors, and cursors
that do not pile up."""

from __future__ import annotations

import pytest

from schemas import ErrorCode, TosmError
from schemas.replica import SnapshotRequest
from services.knowledge.snapshots import SnapshotPages, pages_of


def test_pages_end_at_line_ends_and_join_to_the_text() -> None:
    text = b"".join(b"<s%d> <p> <o%d> .\n" % (i, i) for i in range(200))
    for size in (1, 17, 100, 1000, len(text), 10 * len(text)):
        parts = pages_of(text, size)
        assert b"".join(parts) == text
        assert all(p.endswith(b"\n") for p in parts)
        assert all(len(p) <= size or p.count(b"\n") == 1 for p in parts)  # only a line longer than a page is longer
    assert pages_of(b"", 10) == []
    assert pages_of(b"no newline at the end", 5) == [b"no newline at the end"]


class _Map:
    def __init__(self) -> None:
        self.revision = 3
        self.takes = 0

    def take(self) -> tuple[int, str, list[tuple[str, bytes]]]:
        self.takes += 1
        lines = b"".join(b"<a%d> <p> <r%d> .\n" % (i, self.revision) for i in range(50))
        return self.revision, "paper", [("tbox", b"<t> <p> <o> .\n"), ("asserted", lines)]


def test_every_page_of_a_cursor_is_from_its_one_snapshot() -> None:
    m = _Map()
    clock = [0.0]
    ids = iter(f"c{i}" for i in range(100))
    pages = SnapshotPages(m.take, page_bytes=200, clock=lambda: clock[0], ids=lambda: next(ids))
    first = pages.page(SnapshotRequest())
    assert (first.cursor, first.page, first.graph, first.revision, first.site) == ("c0", 0, "tbox", 3, "paper")
    m.revision = 4  # the map moves on: the cursor's pages do not
    got = [first] + [pages.page(SnapshotRequest(cursor="c0", page=k)) for k in range(1, first.pages)]
    assert {p.revision for p in got} == {3} and m.takes == 1
    assert [p.graph for p in got] == ["tbox"] + ["asserted"] * (first.pages - 1)
    assert b"".join(p.ntriples for p in got[1:]).count(b"<r3>") == 50
    again = pages.page(SnapshotRequest(cursor="c0", page=first.pages - 1))  # the last reply was lost: asked again
    assert again == got[-1]
    clock[0] += 31.0  # done 30 s ago: gone
    with pytest.raises(TosmError) as e:
        pages.page(SnapshotRequest(cursor="c0", page=1))
    assert e.value.code is ErrorCode.NOT_FOUND and "ask page 0 without a cursor" in e.value.message
    assert pages.page(SnapshotRequest()).revision == 4 and m.takes == 2


def test_bad_asks_get_clear_errors_and_cursors_do_not_pile_up() -> None:
    m = _Map()
    clock = [0.0]
    pages = SnapshotPages(m.take, page_bytes=200, keep=2, idle_s=60.0, clock=lambda: clock[0])
    for req, code, words in ((SnapshotRequest(page=-1), ErrorCode.BAD_REQUEST, "from 0"),
                             (SnapshotRequest(page=2), ErrorCode.BAD_REQUEST, "without a cursor first"),
                             (SnapshotRequest(cursor="nope"), ErrorCode.NOT_FOUND, "no snapshot 'nope'")):
        with pytest.raises(TosmError) as e:
            pages.page(req)
        assert e.value.code is code and words in e.value.message
    a = pages.page(SnapshotRequest())
    with pytest.raises(TosmError) as e:
        pages.page(SnapshotRequest(cursor=a.cursor, page=a.pages))
    assert e.value.code is ErrorCode.BAD_REQUEST and f"pages 0 to {a.pages - 1}" in e.value.message
    clock[0] = 1.0
    b = pages.page(SnapshotRequest())
    clock[0] = 2.0
    pages.page(SnapshotRequest(cursor=b.cursor, page=1))  # b asked last: a is the oldest asked
    c = pages.page(SnapshotRequest())
    assert pages.open == 2
    with pytest.raises(TosmError):
        pages.page(SnapshotRequest(cursor=a.cursor, page=1))
    pages.page(SnapshotRequest(cursor=b.cursor, page=2))
    clock[0] = 70.0  # c unasked for 60 s and more
    with pytest.raises(TosmError):
        pages.page(SnapshotRequest(cursor=c.cursor, page=1))
    assert pages.open == 0
