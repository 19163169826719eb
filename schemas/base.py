"""Message base: frozen keyword-only dataclasses with a type tag and a version.

Pure Python: no msgpack here. `schemas.codec` is the only module that knows the wire format.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, ClassVar, TypeVar, dataclass_transform

__all__ = ["Message", "message", "REGISTRY"]

T = TypeVar("T")

REGISTRY: dict[str, type[Message]] = {}


class Message:
    """Marker base of every top-level message; subclasses set TYPE and VERSION."""

    TYPE: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1
    # Fields whose value depends on wall-clock timing; replay checks mask them.
    VOLATILE: ClassVar[frozenset[str]] = frozenset()
    # Fields (tuples of records) sent in the table form of schemas/tables.py: one row per record.
    TABLES: ClassVar[frozenset[str]] = frozenset()


@dataclass_transform(kw_only_default=True, frozen_default=True)
def message(type_name: str, version: int = 1, volatile: tuple[str, ...] = (),
            tables: tuple[str, ...] = ()) -> Callable[[type[T]], type[T]]:
    """Class decorator: make a frozen keyword-only dataclass and register it under its tag.
    `tables`: its fields of many records, sent as tables (schemas/tables.py)."""

    def wrap(cls: type[T]) -> type[T]:
        if type_name in REGISTRY:
            raise ValueError(f"message type {type_name!r} registered twice")
        cls.TYPE = type_name  # type: ignore[attr-defined]
        cls.VERSION = version  # type: ignore[attr-defined]
        cls.VOLATILE = frozenset(volatile)  # type: ignore[attr-defined]
        cls.TABLES = frozenset(tables)  # type: ignore[attr-defined]
        dc: Any = dataclasses.dataclass(frozen=True, kw_only=True)(cls)
        REGISTRY[type_name] = dc
        return dc

    return wrap


@dataclass_transform(kw_only_default=True, frozen_default=True)
def record(cls: type[T]) -> type[T]:
    """A nested record (no tag of its own): frozen keyword-only dataclass."""
    return dataclasses.dataclass(frozen=True, kw_only=True)(cls)
