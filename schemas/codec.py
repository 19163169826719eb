"""The one wire codec of tosmnav: messages <-> msgpack maps. The only msgpack import.

A message is a msgpack map of its fields plus `_type` (the tag) and `_v` (the version). Clients
that carry no library of ours may omit both: a key accepts plain maps of its own type. A tag or a
version that does not match is an error, never a guess.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import types
import typing
from typing import Any, TypeVar, get_type_hints

import msgpack

from .base import REGISTRY, Message
from .errors import DecodeError, ErrorCode

__all__ = ["encode", "decode", "to_wire", "from_wire", "pack", "unpack", "MAX_PAYLOAD", "MSGPACK"]

M = TypeVar("M", bound=Message)
MAX_PAYLOAD = 8 * 1024 * 1024  # bytes; larger payloads are refused before decoding
MSGPACK = "application/msgpack"
_NONE = type(None)


def pack(value: Any) -> bytes:
    """msgpack of plain values (maps, lists, strings, numbers, bytes)."""
    return msgpack.packb(value, use_bin_type=True)  # type: ignore[no-any-return]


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
        out: dict[str, Any] = {"_type": value.TYPE, "_v": value.VERSION}
        out.update(_fields_to_wire(value))
        return out
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _fields_to_wire(value)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple | list):
        return [to_wire(v) for v in value]
    if isinstance(value, dict):
        return {k: to_wire(v) for k, v in value.items()}
    return value


def _fields_to_wire(value: Any) -> dict[str, Any]:
    return {f.name: to_wire(getattr(value, f.name)) for f in dataclasses.fields(value)}


def encode(msg: Message) -> bytes:
    return pack(to_wire(msg))


def decode(data: bytes, cls: type[M]) -> M:
    """Decode bytes into a message of `cls`; any defect raises DecodeError with the reason."""
    return from_wire(cls, unpack(data))


def decode_any(data: bytes) -> Message:
    """Decode a tagged message of any registered type."""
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
    return _record(cls, body, cls.TYPE)  # type: ignore[no-any-return]


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


def _record(cls: type, body: Any, path: str) -> Any:
    if not isinstance(body, dict):
        raise DecodeError(f"{path}: expected a map, got {type(body).__name__}", ErrorCode.BAD_REQUEST)
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(str(k) for k in body if k not in fields)
    if unknown:
        raise DecodeError(f"{path}: unknown field(s) {', '.join(unknown)}", ErrorCode.BAD_REQUEST)
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name in body:
            kwargs[name] = _convert(hints[name], body[name], f"{path}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise DecodeError(f"{path}: missing required field '{name}'", ErrorCode.BAD_REQUEST)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise DecodeError(f"{path}: {exc}", ErrorCode.BAD_REQUEST) from None


def _convert(tp: Any, value: Any, path: str) -> Any:  # noqa: C901 - one switch over type forms
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and _NONE in args:
            return None
        errors = []
        for arg in args:
            if arg is _NONE:
                continue
            try:
                return _convert(arg, value, path)
            except DecodeError as exc:
                errors.append(exc.message)
        raise DecodeError(errors[0] if len(errors) == 1 else f"{path}: no alternative matches", ErrorCode.BAD_REQUEST)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise DecodeError(f"{path}: expected a list, got {type(value).__name__}", ErrorCode.BAD_REQUEST)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise DecodeError(f"{path}: expected {len(args)} items, got {len(value)}", ErrorCode.BAD_REQUEST)
        return tuple(_convert(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin is dict:
        if not isinstance(value, dict):
            raise DecodeError(f"{path}: expected a map, got {type(value).__name__}", ErrorCode.BAD_REQUEST)
        kt, vt = args
        return {_convert(kt, k, f"{path}.key"): _convert(vt, v, f"{path}[{k!r}]") for k, v in value.items()}
    if isinstance(tp, type):
        if issubclass(tp, enum.Enum):
            try:
                return tp(value)
            except ValueError:
                allowed = ", ".join(str(m.value) for m in tp)  # type: ignore[attr-defined]
                raise DecodeError(f"{path}: {value!r} is not one of {allowed}", ErrorCode.BAD_REQUEST) from None
        if dataclasses.is_dataclass(tp):
            return _record(tp, value, path)
        if tp is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise DecodeError(f"{path}: expected a number, got {type(value).__name__}", ErrorCode.BAD_REQUEST)
            if value != value or value in (float("inf"), float("-inf")):
                raise DecodeError(f"{path}: expected a finite number, got {value}", ErrorCode.BAD_REQUEST)
            return float(value)
        if tp is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise DecodeError(f"{path}: expected an integer, got {type(value).__name__}", ErrorCode.BAD_REQUEST)
            return value
        if tp is bool:
            if not isinstance(value, bool):
                raise DecodeError(f"{path}: expected true or false, got {type(value).__name__}", ErrorCode.BAD_REQUEST)
            return value
        if tp is str:
            if not isinstance(value, str):
                raise DecodeError(f"{path}: expected a string, got {type(value).__name__}", ErrorCode.BAD_REQUEST)
            return value
        if tp is bytes:
            if not isinstance(value, bytes):
                raise DecodeError(f"{path}: expected bytes, got {type(value).__name__}", ErrorCode.BAD_REQUEST)
            return value
    raise DecodeError(f"{path}: unsupported field type {tp!r}", ErrorCode.INTERNAL)
