"""JSON Schema (draft 2020-12) of every message type, derived from the dataclasses.

`python -m schemas.jsonschema` rewrites `schemas/json/`; a test fails when the files and the
dataclasses disagree. msgpack maps have the same shape as the JSON objects described here (bytes
fields are msgpack bin).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import json
import sys
import types
import typing
from pathlib import Path
from typing import Any, get_type_hints

from . import messages  # noqa: F401 - registers every message type
from .base import REGISTRY, Message
from .tables import is_flat_pairs

__all__ = ["schema_of", "schema_for", "write_all", "JSON_DIR"]

JSON_DIR = Path(__file__).parent / "json"
_NONE = type(None)


def _type_schema(tp: Any, defs: dict[str, Any]) -> dict[str, Any]:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        alts = [_type_schema(a, defs) for a in args if a is not _NONE]
        if _NONE in args:
            alts.append({"type": "null"})
        return alts[0] if len(alts) == 1 else {"anyOf": alts}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _type_schema(args[0], defs)}
        return {"type": "array", "prefixItems": [_type_schema(a, defs) for a in args],
                "minItems": len(args), "maxItems": len(args)}
    if origin is dict:
        return {"type": "object", "additionalProperties": _type_schema(args[1], defs)}
    if isinstance(tp, type):
        if issubclass(tp, enum.Enum):
            return {"type": "string", "enum": [m.value for m in tp]}
        if dataclasses.is_dataclass(tp):
            name = tp.__name__
            if name not in defs:
                defs[name] = {}
                defs[name] = _record_schema(tp, defs)
            return {"$ref": f"#/$defs/{name}"}
        return {bool: {"type": "boolean"}, int: {"type": "integer"}, float: {"type": "number"},
                str: {"type": "string"}, bytes: {"type": "string", "contentEncoding": "msgpack-bin"}}[tp]
    raise TypeError(f"no JSON Schema for {tp!r}")


_FLAT = {"type": "array", "items": {"type": "number"}, "description": "pairs flat: x0, y0, x1, y1, ..."}


def _table_schema(tp: Any, defs: dict[str, Any]) -> dict[str, Any]:
    """A `tuple[Record, ...]` field in the table form of schemas/tables.py."""
    record = typing.get_args(tp)[0]
    hints = get_type_hints(record)
    fields = dataclasses.fields(record)
    row = {"type": "array", "prefixItems": [_FLAT if is_flat_pairs(hints[f.name]) else _type_schema(hints[f.name], defs)
                                            for f in fields],
           "minItems": len(fields), "maxItems": len(fields)}
    return {"type": "object", "description": f"{record.__name__} records as a table: the field names, then one "
            "row of values per record in that order", "properties": {
                "fields": {"const": [f.name for f in fields]}, "rows": {"type": "array", "items": row}},
            "required": ["fields", "rows"], "additionalProperties": False}


def _record_schema(cls: type, defs: dict[str, Any]) -> dict[str, Any]:
    hints = get_type_hints(cls)
    props: dict[str, Any] = {}
    required: list[str] = []
    tables: frozenset[str] = getattr(cls, "TABLES", frozenset())
    for f in dataclasses.fields(cls):
        props[f.name] = (_table_schema if f.name in tables else _type_schema)(hints[f.name], defs)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
        elif f.default is not dataclasses.MISSING and isinstance(f.default, str | int | float | bool):
            props[f.name]["default"] = f.default.value if isinstance(f.default, enum.Enum) else f.default
    if issubclass(cls, Message):  # tagged, also where it is nested in another message
        props = {"_type": {"const": cls.TYPE}, "_v": {"const": cls.VERSION}, **props}
    out: dict[str, Any] = {"type": "object", "properties": props, "additionalProperties": False}
    if required:
        out["required"] = required
    return out


def schema_of(cls: type[Message]) -> dict[str, Any]:
    defs: dict[str, Any] = {}
    body = _record_schema(cls, defs)
    out: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"https://w3id.org/tosmnav/schemas/{cls.TYPE}.v{cls.VERSION}.json",
        "title": cls.TYPE,
        "description": (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else cls.TYPE,
        **body,
    }
    if defs:
        out["$defs"] = dict(sorted(defs.items()))
    return out


@functools.cache
def _cached(name: str) -> str | None:
    cls = REGISTRY.get(name)
    return json.dumps(schema_of(cls)) if cls is not None else None


def schema_for(name: str) -> dict[str, Any] | None:
    text = _cached(name)
    return json.loads(text) if text is not None else None


def render_all() -> dict[str, str]:
    return {f"{name}.schema.json": json.dumps(schema_of(cls), indent=2, sort_keys=False) + "\n"
            for name, cls in sorted(REGISTRY.items())}


def write_all(directory: Path = JSON_DIR) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for fname, text in render_all().items():
        path = directory / fname
        path.write_text(text)
        out.append(path)
    return out


if __name__ == "__main__":
    for p in write_all():
        sys.stdout.write(f"{p}\n")
