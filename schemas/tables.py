"""The table form of a message's long sequences of records (`message(tables=...)`): one list of
field names, then one positional row per record, instead of one map per record.

A robot's on-demand database at the 100x site holds 27k place and object records: as maps, every
record repeats its 9-15 keys (5.6 MB) and msgpack makes a dict per record that the decoder then
reads key by key. As rows, the keys are sent once and the decoder checks each field's column in
one pass at C speed (`set(map(type, column))`), then makes the records without a Python call per
field. Pure: plain values in, records out; `schemas.codec` packs and unpacks them.

    {"fields": ["name", "classes", ...], "rows": [["room1", ["Room"], ...], ...]}

`fields` must be the record's fields in their declared order (a sender of another version is told
so, never misread). A field of pairs of numbers (`tuple[tuple[float, float], ...]`, a boundary)
is sent flat in a row, `[x0, y0, x1, y1, ...]`: 44k pairs of a campus database are then not 44k
arrays to unpack and check one by one.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import functools
import itertools
import math
import operator
import types
import typing
from collections.abc import Callable, Sequence
from typing import Any

from .errors import DecodeError, ErrorCode

__all__ = ["table_decoder", "row_encoder", "packed_encoder", "RowCache", "RowMemo", "PackedRows", "is_flat_pairs",
           "fills_dict", "records_from_dicts"]

_NONE = type(None)
_PRIM = (str, int, bool, bytes)
_not_none = functools.partial(operator.is_not, None)
_MISS = object()
Column = Sequence[Any]
Check = Callable[[Column], "list[Any] | Column | None"]  # the decoded column, or None: look one by one


def _types(col: Any) -> set[type]:
    return set(map(type, col))


def _optional(tp: Any) -> tuple[Any, bool]:
    """(the type inside an optional, whether None is allowed)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        inner = [a for a in args if a is not _NONE]
        if len(inner) == 1:
            return inner[0], _NONE in args
    return tp, False


def _finite(floats: Any) -> bool:
    """Whether floats (all of type float) are all finite, by their sum at C speed: a NaN or an
    infinity makes it so, and so does an overflow (then the column is looked at one by one)."""
    return math.isfinite(sum(floats))


def is_flat_pairs(tp: Any) -> bool:
    """Whether a table sends a field of type `tp` flat (pairs of numbers)."""
    if typing.get_origin(tp) is not tuple:
        return False
    args = typing.get_args(tp)
    return len(args) == 2 and args[1] is Ellipsis and typing.get_origin(args[0]) is tuple and \
        typing.get_args(args[0]) == (float, float)


def flatten(pairs: Any) -> list[Any]:
    return list(itertools.chain.from_iterable(pairs))


def _flat_points(col: Column) -> list[Any] | None:
    """A column of flat pairs (each an even-length list of finite floats), as tuples of pairs."""
    if not (_types(col) <= {list, tuple} and not any(n % 2 for n in set(map(len, col)))):
        return None
    flat = list(itertools.chain.from_iterable(col))
    if not (_types(flat) <= {float} and _finite(flat)):
        return None
    it = iter(flat)
    pairs = iter(list(zip(it, it, strict=False)))  # an even count: checked above
    return list(map(tuple, map(itertools.islice, itertools.repeat(pairs), map(operator.floordiv, map(len, col),
                                                                              itertools.repeat(2)))))


def _flat_decoder(decoder_of: Callable[[Any], Any]) -> Callable[[Any, str], tuple[tuple[float, float], ...]]:
    """One flat value's decoder, with the place of a defect (ints taken as floats)."""
    num = decoder_of(float)

    def dec(value: Any, path: str) -> tuple[tuple[float, float], ...]:
        if type(value) not in (list, tuple):
            raise DecodeError(f"{path}: expected a list of numbers x0, y0, x1, y1, ..., got {type(value).__name__}",
                              ErrorCode.BAD_REQUEST)
        if len(value) % 2:
            raise DecodeError(f"{path}: expected pairs of numbers (an even count), got {len(value)}",
                              ErrorCode.BAD_REQUEST)
        xs = [num(v, f"{path}[{i}]") for i, v in enumerate(value)]
        it = iter(xs)
        return tuple(zip(it, it, strict=False))  # an even count: checked above

    return dec


def _check_for(tp: Any) -> Check | None:  # noqa: C901 - one switch over the field types records use
    """A whole-column check of field type `tp` (None: no fast form; each value is decoded alone)."""
    inner, optional = _optional(tp)
    allowed = {inner, _NONE} if optional else {inner}
    if inner in _PRIM:
        return lambda col: col if _types(col) <= allowed else None
    if inner is float:
        def floats(col: Column) -> Column | None:
            if not _types(col) <= allowed:
                return None  # ints among them (taken as floats) or a wrong type: one by one
            return col if _finite(filter(_not_none, col) if optional else col) else None
        return floats
    if isinstance(inner, type) and issubclass(inner, enum.Enum):
        members: dict[Any, Any] = {m.value: m for m in inner}
        if optional:
            members[None] = None

        def enums(col: Column) -> list[Any] | None:
            try:
                out = list(map(members.get, col, itertools.repeat(_MISS)))
            except TypeError:  # an unhashable value
                return None
            return None if any(map(operator.is_, out, itertools.repeat(_MISS))) else out
        return enums
    if optional or typing.get_origin(inner) is not tuple:
        return None
    args = typing.get_args(inner)
    if len(args) != 2 or args[1] is not Ellipsis:
        return None
    item = args[0]
    if item in _PRIM:
        def strings(col: Column) -> list[Any] | None:
            if not (_types(col) <= {list, tuple} and _types(itertools.chain.from_iterable(col)) <= {item}):
                return None
            seqs = list(map(tuple, col))
            memo: dict[Any, Any] = {}
            return list(map(memo.setdefault, seqs, seqs))  # equal tuples shared (classes, parents)
        return strings
    if is_flat_pairs(inner):
        return _flat_points
    return None


def _dict_maker(names: Sequence[str]) -> Callable[..., dict[str, Any]]:
    """A function of one value per field, in order, that returns the record's field map: a dict
    display, which CPython builds in one instruction (no pair per field, as `dict(zip(...))`
    makes). The names are a dataclass's fields (identifiers), never a sender's."""
    if not all(n.isidentifier() for n in names):
        raise ValueError(f"not field names: {names!r}")
    args = [f"_{i}" for i in range(len(names))]  # positional names that no field name can shadow
    src = (f"def make({', '.join(args)}):\n"
           f"    return {{{', '.join(f'{n!r}: {a}' for n, a in zip(names, args, strict=True))}}}\n")
    scope: dict[str, Any] = {}
    exec(src, {"__builtins__": {}}, scope)  # noqa: S102 - source made above from identifiers only
    return scope["make"]


def fills_dict(cls: type) -> bool:
    """Whether a `cls` record may be made by setting its `__dict__` whole: a dataclass without
    invariants (`__post_init__`) or slots, whose frozen `__init__` would set each field with its
    own `object.__setattr__`."""
    return dataclasses.is_dataclass(cls) and not hasattr(cls, "__post_init__") and not hasattr(cls, "__slots__")


def records_from_dicts(cls: type, dicts: Any, n: int) -> list[Any]:
    """`n` records of `cls` (`fills_dict`) from an iterable of their field dicts, each dict set
    whole as one record's `__dict__`, every loop in C."""
    objs: list[Any] = list(map(object.__new__, itertools.repeat(cls, n)))
    collections.deque(map(object.__setattr__, objs, itertools.repeat("__dict__"), dicts), maxlen=0)
    return objs


def table_decoder(cls: type, decoder_of: Callable[[Any], Any],
                  stream: Callable[[bytes], list[Any]]) -> Callable[[Any, str], tuple[Any, ...]]:
    """A decoder of the table form of a `tuple[cls, ...]` field; `decoder_of(tp)` is the codec's
    decoder of one value of type `tp` (for a column no fast check takes, and for its error);
    `stream` unpacks packed rows one after another (for `PackedRows`)."""
    hints = typing.get_type_hints(cls)
    fields = dataclasses.fields(cls)
    names = [f.name for f in fields]
    width = len(names)
    plan: list[tuple[str, Check | None, Any]] = [(f.name, _check_for(hints[f.name]), hints[f.name]) for f in fields]
    fast = fills_dict(cls)
    make = _dict_maker(names)
    memo = _memo(cls, stream)

    def dec_table(value: Any, path: str) -> tuple[Any, ...]:
        if type(value) is not dict:
            raise DecodeError(f"{path}: expected a table (a map of fields and rows), got {type(value).__name__}",
                              ErrorCode.BAD_REQUEST)
        if value.keys() != {"fields", "rows"}:
            raise DecodeError(f"{path}: a table has exactly the keys fields and rows, got "
                              f"{', '.join(sorted(map(str, value)))}", ErrorCode.BAD_REQUEST)
        if value["fields"] != names:
            raise DecodeError(f"{path}.fields: expected the {cls.__name__} fields {names}, got {value['fields']!r}",
                              ErrorCode.BAD_REQUEST)
        rows = value["rows"]
        if type(rows) is PackedRows:
            return memo.records(rows.rows, made, path)
        if type(rows) is not list:
            raise DecodeError(f"{path}.rows: expected a list, got {type(rows).__name__}", ErrorCode.BAD_REQUEST)
        return made(rows, path)

    def made(rows: list[Any], path: str) -> tuple[Any, ...]:
        if not rows:
            return ()
        if not (_types(rows) <= {list, tuple} and set(map(len, rows)) == {width}):
            i, row = next((i, r) for i, r in enumerate(rows) if type(r) not in (list, tuple) or len(r) != width)
            what = f"{len(row)} values" if type(row) in (list, tuple) else type(row).__name__
            raise DecodeError(f"{path}.rows[{i}]: expected a list of {width} values, got {what}", ErrorCode.BAD_REQUEST)
        columns = []
        for (name, check, tp), col in zip(plan, zip(*rows, strict=False), strict=True):  # rows of one width
            out = check(col) if check is not None else None
            if out is None:
                dec = _flat_decoder(decoder_of) if is_flat_pairs(tp) else decoder_of(tp)
                out = [dec(v, f"{path}.rows[{i}].{name}") for i, v in enumerate(col)]
            columns.append(out)
        dicts = map(make, *columns)  # one field map per row, from its values (no pair per field)
        if not fast:
            try:
                return tuple(cls(**d) for d in dicts)
            except (TypeError, ValueError) as exc:
                raise DecodeError(f"{path}: {exc}", ErrorCode.BAD_REQUEST) from None
        return tuple(records_from_dicts(cls, dicts, len(rows)))

    return dec_table


class PackedRows:
    """A table's rows as the packed bytes of each (the codec's scan of a large payload), so that a
    row decoded before is found by its bytes (`RowMemo`) instead of being unpacked and made again."""

    __slots__ = ("rows",)

    def __init__(self, rows: list[bytes]) -> None:
        self.rows = rows


class RowMemo:
    """The records of one type decoded from the packed rows seen before, by those bytes.

    An asker that holds many robots' databases (a planner) gets the same place and object records
    in each: the service packs each record once (`RowCache`), so equal records arrive as equal
    bytes. A row seen before is then a dict look-up, and the record is shared with the databases
    that hold it already (records are frozen). Rows not seen are unpacked together and made by the
    table's column path. Past `max_rows` it keeps only the rows of the table it decodes then."""

    def __init__(self, stream: Callable[[bytes], list[Any]], max_rows: int = 200_000) -> None:
        self.max_rows = max_rows
        self._stream = stream
        self._seen: dict[bytes, Any] = {}

    def __len__(self) -> int:
        return len(self._seen)

    def records(self, rows: list[bytes], made: Callable[[list[Any], str], tuple[Any, ...]], path: str,
                ) -> tuple[Any, ...]:
        seen = self._seen
        got = list(map(seen.get, rows))
        missing = list(itertools.compress(range(len(rows)), map(operator.is_, got, itertools.repeat(None))))
        if missing:
            fresh = list(map(rows.__getitem__, missing))
            # a defect here is named by its place among these rows only: the codec then decodes the
            # payload again the plain way, which names its place among all of them
            recs = made(self._stream(b"".join(fresh)), path)
            for i, r in zip(missing, recs, strict=True):
                got[i] = r
            seen.update(zip(fresh, recs, strict=True))
            if len(seen) > self.max_rows:
                self._seen = dict(zip(rows, got, strict=True))
        return tuple(got)


_MEMOS: dict[type, RowMemo] = {}


def _memo(cls: type, stream: Callable[[bytes], list[Any]]) -> RowMemo:
    """The one memo of `cls`'s rows in this process (shared by every message with a table of them)."""
    memo = _MEMOS.get(cls)
    if memo is None:
        memo = _MEMOS.setdefault(cls, RowMemo(stream))
    return memo


def _native(tp: Any) -> bool:
    """Whether msgpack packs a value of `tp` as its wire form as it is (tuples as arrays, a str
    enum as its string, an int enum as its number)."""
    inner, _opt = _optional(tp)
    if inner in (*_PRIM, float):
        return True
    if is_flat_pairs(inner):
        return False
    if isinstance(inner, type) and issubclass(inner, enum.Enum):
        return issubclass(inner, enum.StrEnum | enum.IntEnum)
    if typing.get_origin(inner) is tuple:
        return all(a is Ellipsis or _native(a) for a in typing.get_args(inner))
    return False


def _row_packer(record: type, names: list[str], row: Callable[[Any], Any], pack: Callable[[Any], bytes],
                ) -> Callable[[Any], bytes]:
    """A packer of one record's row: its values as they are where msgpack packs them so (tuples,
    str enums), converted where not (flat pairs)."""
    getter = _getter(names)
    hints = typing.get_type_hints(record)
    if native_rows(record):
        return lambda r: pack(getter(r))
    flat = [i for i, n in enumerate(names) if is_flat_pairs(hints[n])]
    if len(flat) + sum(_native(hints[n]) for n in names) < len(names):
        return lambda r: pack(row(r))

    def flat_row(r: Any) -> bytes:
        vals = list(getter(r))
        for i in flat:
            vals[i] = list(itertools.chain.from_iterable(vals[i]))
        return pack(vals)

    return flat_row


def _getter(names: list[str]) -> Callable[[Any], tuple[Any, ...]]:
    """The tuple of a record's values of `names` (attrgetter gives a bare value for one name)."""
    return operator.attrgetter(*names) if len(names) > 1 else (lambda r: (getattr(r, names[0]),))


def native_rows(cls: type) -> bool:
    """Whether every field of `cls` packs as it is (`row_encoder` then needs no conversion)."""
    hints = typing.get_type_hints(cls)
    return all(_native(hints[f.name]) for f in dataclasses.fields(cls))


def row_encoder(cls: type, encoder_of: Callable[[Any], Any]) -> tuple[list[str], Callable[[Any], Sequence[Any]]]:
    """(the field names, a maker of one record's row of plain values); `encoder_of(tp)` is the
    codec's encoder of a value of type `tp` (None: plain already)."""
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    getter = _getter(names)
    convs = [flatten if is_flat_pairs(hints[n]) else encoder_of(hints[n]) for n in names]
    if all(c is None for c in convs):
        return names, lambda r: list(getter(r))

    def row(r: Any) -> list[Any]:
        return [v if c is None or v is None else c(v) for c, v in zip(convs, getter(r), strict=True)]

    return names, row


def _map_head(n: int) -> bytes:
    """The msgpack head of a map of `n` entries (the shortest form, as msgpack writes it)."""
    return bytes((0x80 | n,)) if n < 16 else (b"\xde" + n.to_bytes(2, "big") if n < 1 << 16 else b"\xdf" + n.to_bytes(4, "big"))


def _array_head(n: int) -> bytes:
    return bytes((0x90 | n,)) if n < 16 else (b"\xdc" + n.to_bytes(2, "big") if n < 1 << 16 else b"\xdd" + n.to_bytes(4, "big"))


class RowCache:
    """Each record's packed row, kept by the record's identity with the record itself (so an id
    is not reused while kept): a service sends the same records in many robots' databases, and
    packs each once. Past `max_rows` (twice the 100x site's records) it keeps only the rows of the
    table it packs then: the records an update replaced would otherwise stay alive in it."""

    def __init__(self, max_rows: int = 60_000) -> None:
        self.max_rows = max_rows
        self._rows: dict[int, tuple[Any, bytes]] = {}

    def __len__(self) -> int:
        return len(self._rows)

    def prefill(self, records: Sequence[Any], rows: Sequence[bytes]) -> int:
        """Keep `rows` as the packed rows of `records` (one each, as the table's row packer packs
        them: rows packed before and stored, recordcache.py); nothing past `max_rows`. How many kept."""
        if len(records) != len(rows) or len(self._rows) + len(records) > self.max_rows:
            return 0
        self._rows.update(zip(map(id, records), zip(records, rows, strict=True), strict=True))
        return len(records)

    def rows(self, records: Sequence[Any], pack_row: Callable[[Any], bytes]) -> bytes:
        """The packed rows of `records`, one after another (those not kept are packed and kept)."""
        got = list(map(self._rows.get, map(id, records), itertools.repeat(_NOT_KEPT)))
        hits = list(map(operator.is_, map(operator.itemgetter(0), got), records))
        if not all(hits):
            for i in itertools.compress(range(len(records)), map(operator.not_, hits)):
                r = records[i]
                got[i] = self._rows[id(r)] = (r, pack_row(r))
            if len(self._rows) > self.max_rows:
                self._rows = dict(zip(map(id, records), got, strict=True))
        return b"".join(map(operator.itemgetter(1), got))


_NOT_KEPT: tuple[Any, bytes] = (_MISS, b"")


@functools.cache
def table_row_packer(cls: type, name: str, pack: Callable[[Any], bytes], encoder_of: Callable[[Any], Any],
                     table_record: Callable[[type, str], type]) -> Callable[[Any], bytes]:
    """The packer of one row of `cls`'s table field `name`: the bytes `packed_encoder` puts in the
    table for a record (and keeps in a RowCache)."""
    record = table_record(cls, name)
    names, row = row_encoder(record, encoder_of)
    return _row_packer(record, names, row, pack)


def packed_encoder(cls: type, pack: Callable[[Any], bytes], encoder_of: Callable[[Any], Any],
                   table_record: Callable[[type, str], type]) -> Callable[[Any, RowCache], bytes]:
    """An encoder of a message with table fields to the bytes `pack` gives of its plain form (the
    same bytes), each table's rows taken from a `RowCache`."""
    return _packed(cls, pack, encoder_of, table_record)


@functools.cache
def _packed(cls: type, pack: Callable[[Any], bytes], encoder_of: Callable[[Any], Any],
            table_record: Callable[[type, str], type]) -> Callable[[Any, RowCache], bytes]:
    hints = typing.get_type_hints(cls)
    fields = dataclasses.fields(cls)
    head = _map_head(len(fields) + 2) + pack("_type") + pack(cls.TYPE) + pack("_v") + pack(cls.VERSION)  # type: ignore[attr-defined]
    plan: list[tuple[str, bytes, Any, tuple[bytes, Callable[[Any], bytes]] | None]] = []
    for f in fields:
        table = None
        if f.name in cls.TABLES:  # type: ignore[attr-defined]
            names = [g.name for g in dataclasses.fields(table_record(cls, f.name))]
            pack_row = table_row_packer(cls, f.name, pack, encoder_of, table_record)
            table = (_map_head(2) + pack("fields") + pack(names) + pack("rows"), pack_row)
        plan.append((f.name, pack(f.name), encoder_of(hints[f.name]), table))

    def enc(msg: Any, cache: RowCache) -> bytes:
        parts = [head]
        for name, key, conv, table in plan:
            v = getattr(msg, name)
            parts.append(key)
            if table is None:
                parts.append(pack(v if conv is None or v is None else conv(v)))
            else:
                parts += (table[0], _array_head(len(v)), cache.rows(v, table[1]))
        return b"".join(parts)

    return enc
