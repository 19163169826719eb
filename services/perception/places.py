"""Which leaf place holds a point, as perception decides it (the knowledge service decides
isInsideOf for a reported object the same way). Pure."""

from __future__ import annotations

from collections.abc import Iterable

from schemas.messages import PlaceInfo
from services.domain.geometry import contains

__all__ = ["place_of"]


def place_of(places: Iterable[PlaceInfo], x: float, y: float, z: float = 0.0) -> str | None:
    """The leaf place whose boundary holds (x, y), nearest in height to z (as the knowledge service
    decides isInsideOf for a new object)."""
    best: tuple[float, str] | None = None
    for p in places:
        if not p.is_leaf or not p.boundary or not contains(p.boundary, x, y):
            continue
        dz = abs((p.z or 0.0) - z) if p.z is not None else 0.0
        if best is None or (dz, p.name) < best:
            best = (dz, p.name)
    return best[1] if best is not None and best[0] < 2.5 else None
