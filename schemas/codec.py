"""The one wire codec of tosmnav: messages <-> msgpack maps. The only msgpack import.

A message is a msgpack map of its fields plus `_type` (the tag) and `_v` (the version). Clients
that carry no library of ours may omit both: a key accepts plain maps of its own type. A tag or a
version that does not match is an error, never a guess.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import functools
import types
import typing
from collections.abc import Callable
from typing import Any, TypeVar, get_type_hints

import msgpack

from .base import REGISTRY, Message
from .collector import COLLECTOR_PAUSE
from .errors import DecodeError, ErrorCode
from .tables import PackedRows, RowCache, packed_encoder, row_encoder, table_decoder, table_row_packer

__all__ = ["encode", "decode", "to_wire", "from_wire", "pack", "unpack", "MAX_PAYLOAD", "MSGPACK", "RowCache", "row_packer"]

M = TypeVar("M", bound=Message)
MAX_PAYLOAD = 8 * 1024 * 1024  # bytes; larger payloads are refused before decoding
MSGPACK = "application/msgpack"
_NONE = type(None)


def pack(value: Any) -> bytes:
    """msgpack of plain values (maps, lists, strings, numbers, bytes)."""
    return msgpack.packb(value, use_bin_type=True)


def unpack(data: bytes) -> Any:
    if len(data) > MAX_PAYLOAD:
        raise DecodeError(f"payload of {len(data)} bytes exceeds the {MAX_PAYLOAD}-byte limit", ErrorCode.TOO_LARGE)
    if not data:
        raise DecodeError("empty payload: expected a msgpack map")
    try:
        return msgpack.unpackb(data, raw=False, strict_map_key=True)
    except (msgpack.UnpackException, ValueError, TypeError, OverflowError) as exc:
        raise DecodeError(f"not a msgpack value: {type(exc).__name__}: {exc}") from None


def to_wire(value: Any) -> Any:
    """Plain msgpack-able value of a message, record, enum or container."""
    if isinstance(value, Message):
        cls: type = type(value)
        return _encoder(cls)(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _encoder(type(value))(value)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple | list):
        return [to_wire(v) for v in value]
    if isinstance(value, dict):
        return {k: to_wire(v) for k, v in value.items()}
    return value


_PLAIN = (str, int, float, bool, bytes, type(None))


def _enum_value(v: Any) -> Any:
    return v.value if isinstance(v, enum.Enum) else v


def _enc_for(tp: Any) -> Any:
    """An encoder for values of type `tp`, or None when the value is already plain."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not _NONE]
        if all(a in _PLAIN for a in inner):
            return None
        if len(inner) == 1 and isinstance(inner[0], type) and issubclass(inner[0], enum.Enum):
            return _enum_value  # an optional mode field: as fast as a required one (None passes through)
        return to_wire
    if origin is tuple:
        if all(a in _PLAIN or a is Ellipsis for a in args):
            return list
        if len(args) == 2 and args[1] is Ellipsis:
            item = _enc_for(args[0])
            if item is list:
                return lambda v: [list(x) for x in v]
            if item is None:
                return list
            return lambda v: [item(x) for x in v]
        return to_wire
    if origin is dict:
        return None if args and args[1] in _PLAIN else to_wire
    if isinstance(tp, type):
        if issubclass(tp, enum.Enum):
            return _enum_value
        if dataclasses.is_dataclass(tp):
            return _encoder(tp)
        if tp in _PLAIN:
            return None
    return to_wire


@functools.cache
def _table_record(cls: type, name: str) -> type:
    """The record type of `cls`'s table field `name` (a `tuple[Record, ...]`)."""
    tp = _hints(cls)[name]
    args = typing.get_args(tp)
    if typing.get_origin(tp) is not tuple or len(args) != 2 or args[1] is not Ellipsis or not dataclasses.is_dataclass(args[0]):
        raise TypeError(f"{cls.__name__}.{name}: a table field must be a tuple of records, not {tp!r}")
    return typing.cast(type, args[0])


def _table_enc(record: type) -> Any:
    names, row = row_encoder(record, _enc_for)
    return lambda v: {"fields": list(names), "rows": [row(r) for r in v]}


@functools.cache
def _encoder(cls: type) -> Any:
    hints = _hints(cls)
    tables: frozenset[str] = getattr(cls, "TABLES", frozenset())
    plan = [(f.name, _table_enc(_table_record(cls, f.name)) if f.name in tables else _enc_for(hints[f.name]))
            for f in dataclasses.fields(cls)]
    head = {"_type": cls.TYPE, "_v": cls.VERSION} if issubclass(cls, Message) else {}

    def enc(value: Any) -> dict[str, Any]:
        out = dict(head)
        for name, conv in plan:
            v = getattr(value, name)
            out[name] = v if conv is None or v is None else conv(v)
        return out

    return enc


def row_packer(cls: type, table: str) -> Callable[[Any], bytes]:
    """How `encode` packs one record of `cls`'s table field `table` (what a RowCache keeps): a
    store of packed rows (services/knowledge/recordcache.py) packs them alike."""
    return table_row_packer(cls, table, pack, _enc_for, _table_record)


def encode(msg: Message, rows: RowCache | None = None) -> bytes:
    """msgpack of `msg`. `rows`: the packed rows of records encoded before, reused by identity
    (a service that sends the same records to many askers packs each once)."""
    if not msg.TABLES:
        return pack(to_wire(msg))
    return packed_encoder(type(msg), pack, _enc_for, _table_record)(msg, rows if rows is not None else RowCache())


def decode(data: bytes, cls: type[M]) -> M:
    """Decode bytes into a message of `cls`; any defect raises DecodeError with the reason."""
    scan = len(data) >= _SCAN_ABOVE and bool(cls.TABLES)
    if len(data) < _PAUSE_ABOVE and not scan:
        return from_wire(cls, unpack(data))
    with _PAUSE if len(data) >= _PAUSE_ABOVE else contextlib.nullcontext():
        body = _scan(data, cls.TABLES) if scan else None
        if body is not None:
            try:
                return from_wire(cls, body)
            except DecodeError:
                pass  # decoded again below: its error names the defect's place among all the rows
        return from_wire(cls, unpack(data))


_PAUSE_ABOVE = 1 << 20  # bytes: a payload this large holds tens of thousands of records
_SCAN_ABOVE = 1 << 17  # bytes: a message with tables this large is scanned for its rows' bytes


def _stream(data: bytes) -> list[Any]:
    """The msgpack values packed one after another in `data` (rows the scan skipped over, which
    does not check what `unpack` refuses, such as a map key that is not a string)."""
    u = msgpack.Unpacker(raw=False, strict_map_key=True, max_buffer_size=max(len(data), 1))
    u.feed(data)
    try:
        return list(u)
    except _SCAN_ERRORS as exc:
        raise DecodeError(f"not a msgpack value: {type(exc).__name__}: {exc}") from None


_SCAN_ERRORS = (msgpack.UnpackException, msgpack.OutOfData, ValueError, TypeError, OverflowError)


def _scan(data: bytes, tables: frozenset[str]) -> dict[str, Any] | None:
    """The payload's map with each table's rows left as the packed bytes of each (`PackedRows`), so
    that rows decoded before are looked up by those bytes (tables.RowMemo); None when it is not a
    well-formed map of that layout (the plain decode then says what is wrong)."""
    if len(data) > MAX_PAYLOAD:
        return None
    u = msgpack.Unpacker(raw=False, strict_map_key=True, max_buffer_size=len(data))
    u.feed(data)
    try:
        body: dict[str, Any] = {}
        for _ in range(u.read_map_header()):
            key = u.unpack()
            if type(key) is not str or key not in tables:
                body[key] = u.unpack()
                continue
            table: dict[str, Any] = {}
            for _ in range(u.read_map_header()):
                name = u.unpack()
                if name != "rows":
                    table[name] = u.unpack()
                    continue
                count = u.read_array_header()
                ends = [u.tell()]
                skip, tell, add = u.skip, u.tell, ends.append
                for _ in range(count):
                    skip()
                    add(tell())
                table[name] = PackedRows(list(map(data.__getitem__, map(slice, ends[:-1], ends[1:]))))
            body[key] = table
        if u.tell() != len(data):
            return None  # bytes after the map: the plain decode refuses them
    except _SCAN_ERRORS:
        return None
    return body


# The cyclic collector off while a large payload decodes (as msgpack's own guide advises): what is
# made is acyclic, yet each collection it would set off walks all of it made so far (a robot's 100x
# database: 0.47 s to decode, 0.22 s without them). Shared with every other pause (collector.py).
_PAUSE = COLLECTOR_PAUSE


def decode_any(data: bytes) -> Message:
    """Decode a tagged message of any registered type."""
    if len(data) >= _SCAN_ABOVE:
        cls = _tagged_first(data)
        if cls is not None and cls.TABLES:
            return decode(data, cls)
    if len(data) < _PAUSE_ABOVE:
        return _decode_any(data)
    with _PAUSE:
        return _decode_any(data)


def _tagged_first(data: bytes) -> type[Message] | None:
    """The registered type a payload's first entry names when that entry is its `_type` tag (as
    `encode` writes it), else None."""
    if len(data) > MAX_PAYLOAD:
        return None
    u = msgpack.Unpacker(raw=False, strict_map_key=True, max_buffer_size=len(data))
    u.feed(data)
    try:
        if u.read_map_header() < 1 or u.unpack() != "_type":
            return None
        tag = u.unpack()
    except _SCAN_ERRORS:
        return None
    return REGISTRY.get(tag) if type(tag) is str else None


def _decode_any(data: bytes) -> Message:
    raw = unpack(data)
    if not isinstance(raw, dict) or not isinstance(raw.get("_type"), str):
        raise DecodeError("expected a msgpack map with a '_type' tag", ErrorCode.WRONG_TYPE)
    cls = REGISTRY.get(raw["_type"])
    if cls is None:
        raise DecodeError(f"unknown message type {raw['_type']!r}", ErrorCode.WRONG_TYPE)
    return from_wire(cls, raw)


def from_wire(cls: type[M], raw: Any) -> M:
    if not isinstance(raw, dict):
        raise DecodeError(f"{cls.TYPE}: expected a map, got {type(raw).__name__}", ErrorCode.BAD_REQUEST)
    tag = raw.get("_type", cls.TYPE)
    if tag != cls.TYPE:
        raise DecodeError(f"expected a {cls.TYPE} message, got type tag {tag!r}", ErrorCode.WRONG_TYPE)
    version = raw.get("_v", cls.VERSION)
    if version != cls.VERSION:
        raise DecodeError(
            f"{cls.TYPE} version {version!r} is not supported (this build speaks version {cls.VERSION})",
            ErrorCode.WRONG_VERSION,
        )
    body = {k: v for k, v in raw.items() if k not in ("_type", "_v")}
    return _record(cls, body, cls.TYPE)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


def _record(cls: type, body: Any, path: str) -> Any:
    return _decoder(cls)(body, path)


def _fail(path: str, what: str, value: Any) -> DecodeError:
    return DecodeError(f"{path}: expected {what}, got {type(value).__name__}", ErrorCode.BAD_REQUEST)


def _dec_str(value: Any, path: str) -> Any:
    if type(value) is str:
        return value
    raise _fail(path, "a string", value)


def _dec_bool(value: Any, path: str) -> Any:
    if type(value) is bool:
        return value
    raise _fail(path, "true or false", value)


def _dec_int(value: Any, path: str) -> Any:
    if type(value) is int:
        return value
    raise _fail(path, "an integer", value)


def _dec_float(value: Any, path: str) -> Any:
    t = type(value)
    if t is float:
        if value != value or value in (_INF, -_INF):
            raise DecodeError(f"{path}: expected a finite number, got {value}", ErrorCode.BAD_REQUEST)
        return value
    if t is int:
        return float(value)
    raise _fail(path, "a number", value)


def _dec_bytes(value: Any, path: str) -> Any:
    if type(value) is bytes:
        return value
    raise _fail(path, "bytes", value)


_INF = float("inf")
_PRIMS = {str: _dec_str, bool: _dec_bool, int: _dec_int, float: _dec_float, bytes: _dec_bytes}


@functools.cache
def _decoder(tp: Any) -> Any:  # noqa: C901 - one switch over type forms
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        alts = [_decoder(a) for a in args if a is not _NONE]
        optional = _NONE in args
        if len(alts) == 1:
            (one,) = alts

            def dec_opt(value: Any, path: str) -> Any:
                return None if value is None and optional else one(value, path)

            return dec_opt

        def dec_union(value: Any, path: str) -> Any:
            if value is None and optional:
                return None
            errors = []
            for alt in alts:
                try:
                    return alt(value, path)
                except DecodeError as exc:
                    errors.append(exc.message)
            raise DecodeError(errors[0] if len(errors) == 1 else f"{path}: no alternative matches", ErrorCode.BAD_REQUEST)

        return dec_union
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            item = _decoder(args[0])
            prim = args[0] if args[0] in (str, int, bool, bytes) else None
            pair = _pair_of(args[0])

            def dec_seq(value: Any, path: str) -> Any:
                if type(value) is not list and type(value) is not tuple:
                    raise _fail(path, "a list", value)
                if prim is not None and all(type(v) is prim for v in value):
                    return tuple(value)
                if pair is not None:  # points and edges: pairs of one primitive, checked in one pass
                    try:
                        if pair is float:
                            if all(type(v) is list and type(a) is float and type(b) is float and a - a == 0.0
                                   and b - b == 0.0 for v in value for a, b in (v,)):
                                return tuple([(a, b) for a, b in value])
                        elif all(type(v) is list and type(a) is pair and type(b) is pair for v in value for a, b in (v,)):
                            return tuple([(a, b) for a, b in value])
                    except (TypeError, ValueError):
                        pass  # not pairs: the item decoder says where and why
                return tuple([item(v, f"{path}[{i}]") for i, v in enumerate(value)])

            return dec_seq
        items = [_decoder(a) for a in args]
        n = len(items)
        all_float = all(a is float for a in args)

        def dec_tuple(value: Any, path: str) -> Any:
            if type(value) is not list and type(value) is not tuple:
                raise _fail(path, "a list", value)
            if all_float and len(value) == n and all(type(x) is float and x - x == 0.0 for x in value):
                return tuple(value)  # finite floats: the common case of coordinates
            if len(value) != n:
                raise DecodeError(f"{path}: expected {n} items, got {len(value)}", ErrorCode.BAD_REQUEST)
            return tuple([d(v, f"{path}[{i}]") for i, (d, v) in enumerate(zip(items, value, strict=True))])

        return dec_tuple
    if origin is dict:
        kd, vd = _decoder(args[0]), _decoder(args[1])

        def dec_map(value: Any, path: str) -> Any:
            if type(value) is not dict:
                raise _fail(path, "a map", value)
            return {kd(k, f"{path}.key"): vd(v, f"{path}[{k!r}]") for k, v in value.items()}

        return dec_map
    if isinstance(tp, type):
        if issubclass(tp, enum.Enum):
            allowed = ", ".join(str(m.value) for m in tp)

            def dec_enum(value: Any, path: str) -> Any:
                try:
                    return tp(value)
                except (ValueError, TypeError):
                    raise DecodeError(f"{path}: {value!r} is not one of {allowed}", ErrorCode.BAD_REQUEST) from None

            return dec_enum
        if dataclasses.is_dataclass(tp):
            return _record_decoder(tp)
        if tp in _PRIMS:
            return _PRIMS[tp]
    raise TypeError(f"unsupported field type {tp!r}")


def _record_decoder(cls: type) -> Any:
    hints = _hints(cls)
    fields = dataclasses.fields(cls)
    plan: list[tuple[str, Any]] = [(f.name, _LazyDecoder(hints[f.name])) for f in fields]
    resolved = False
    names = {f.name for f in fields}
    tagged = issubclass(cls, Message)  # a message inside a message keeps its type tag and version
    tag, version = (cls.TYPE, cls.VERSION) if issubclass(cls, Message) else ("", 0)
    if tagged:
        names |= {"_type", "_v"}
    required = [f.name for f in fields
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]

    defaults = {f.name: f.default for f in fields if f.default is not dataclasses.MISSING}
    factories = {f.name: f.default_factory for f in fields if f.default_factory is not dataclasses.MISSING}
    fast = not hasattr(cls, "__post_init__") and not hasattr(cls, "__slots__")

    fields_plan: list[tuple[str, Any, Any, bool]] = []
    tables: frozenset[str] = getattr(cls, "TABLES", frozenset())

    def dec_record(body: Any, path: str) -> Any:
        nonlocal resolved
        if not resolved:  # records may refer to types defined later: resolve on first use
            fields_plan.extend((name, table_decoder(_table_record(cls, name), _decoder, _stream), None, False) if name in tables
                               else (name, _decoder(lazy.tp), *_fast_check(lazy.tp)) for name, lazy in plan)
            resolved = True
        if type(body) is not dict:
            raise DecodeError(f"{path}: expected a map, got {type(body).__name__}", ErrorCode.BAD_REQUEST)
        if not names.issuperset(body):
            unknown = [str(k) for k in body if k not in names]
            raise DecodeError(f"{path}: unknown field(s) {', '.join(sorted(unknown))}", ErrorCode.BAD_REQUEST)
        for name in required:
            if name not in body:
                raise DecodeError(f"{path}: missing required field '{name}'", ErrorCode.BAD_REQUEST)
        if tagged and (body.get("_type", tag) != tag or body.get("_v", version) != version):
            raise DecodeError(f"{path}: expected a {tag} version {version} message, got "
                              f"{body.get('_type')!r} version {body.get('_v')!r}", ErrorCode.WRONG_TYPE)
        kwargs = {}
        for name, dec, prim, optional in fields_plan:
            if name in body:
                value = body[name]
                # the common case inline: a primitive of exactly the field's type (a finite float), or
                # None where allowed; anything else goes through the field's decoder (and its path)
                if (value is None and optional) or (type(value) is prim and (prim is not float or value - value == 0.0)):
                    kwargs[name] = value
                else:
                    kwargs[name] = dec(value, f"{path}.{name}")
        if fast:
            # a frozen dataclass without invariants: fill its __dict__ directly (its __init__ would
            # set the same values one object.__setattr__ at a time)
            obj: Any = object.__new__(cls)
            d = obj.__dict__
            d.update(defaults)
            for name, make in factories.items():
                d[name] = make()
            d.update(kwargs)
            return obj
        try:
            return cls(**kwargs)
        except (TypeError, ValueError) as exc:
            raise DecodeError(f"{path}: {exc}", ErrorCode.BAD_REQUEST) from None

    return dec_record


def _pair_of(tp: Any) -> Any:
    """`p` if `tp` is tuple[p, p] for a primitive p other than bool/int subtleties, else None."""
    if typing.get_origin(tp) is tuple:
        a = typing.get_args(tp)
        if len(a) == 2 and a[0] is a[1] and a[0] in (str, float, bytes):
            return a[0]
    return None


def _fast_check(tp: Any) -> tuple[Any, bool]:
    """(the primitive type a value may have to be taken as is, whether None is taken as is)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        alts = [a for a in typing.get_args(tp) if a is not _NONE]
        optional = len(alts) < len(typing.get_args(tp))
        if len(alts) == 1 and alts[0] in _PRIMS:
            return alts[0], optional
        return None, False
    return (tp, False) if tp in _PRIMS else (None, False)


class _LazyDecoder:
    """Resolves a field's decoder on first use (records may refer to types defined later)."""

    __slots__ = ("tp", "fn")

    def __init__(self, tp: Any) -> None:
        self.tp = tp
        self.fn: Any = None

    def __call__(self, value: Any, path: str) -> Any:
        if self.fn is None:
            self.fn = _decoder(self.tp)
        return self.fn(value, path)
