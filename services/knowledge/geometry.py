"""Place boundaries: WKT polygons in the site frame, point-in-polygon, and which leaf place holds a
point. Pure."""

from __future__ import annotations

import re

__all__ = ["parse_wkt_polygon", "contains", "centroid"]

_POLY = re.compile(r"^\s*POLYGON\s*\(\((.*)\)\)\s*$", re.I)


def parse_wkt_polygon(text: str) -> tuple[tuple[float, float], ...]:
    m = _POLY.match(text)
    if not m:
        raise ValueError(f"not a WKT POLYGON: {text[:60]!r}")
    pts = []
    for pair in m.group(1).split("),(")[0].split(","):
        xs = pair.split()
        if len(xs) < 2:
            raise ValueError(f"bad WKT coordinate {pair!r}")
        pts.append((float(xs[0]), float(xs[1])))
    if len(pts) >= 2 and pts[0] == pts[-1]:
        pts.pop()
    if len(pts) < 3:
        raise ValueError("a polygon needs at least three corners")
    return tuple(pts)


def contains(poly: tuple[tuple[float, float], ...], x: float, y: float) -> bool:
    """Even-odd rule; points on an edge count as inside."""
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if min(x1, x2) - 1e-9 <= x <= max(x1, x2) + 1e-9 and min(y1, y2) - 1e-9 <= y <= max(y1, y2) + 1e-9:
            cross = (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1)
            if abs(cross) < 1e-9:
                return True
        if (y1 > y) != (y2 > y):
            xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < xi:
                inside = not inside
    return inside


def centroid(poly: tuple[tuple[float, float], ...]) -> tuple[float, float]:
    n = len(poly)
    return (sum(p[0] for p in poly) / n, sum(p[1] for p in poly) / n)
