"""Place boundaries: WKT polygons in the site frame and the one point-in-polygon rule.

The rule: a polygon is closed. A point on an edge or a corner (within `EDGE_TOLERANCE` metres of
it) is inside; otherwise the even-odd rule decides. So a point on the east edge of a 10 x 10
square is inside it, and a point on the edge two places share is inside both: a caller that needs
one place breaks the tie itself (by height, by a hint, by name), never by the order of an edge
test. Knowledge (isInsideOf of a reported object), perception, the simulator and the renderer
all use `contains`.
"""

from __future__ import annotations

import math
import re

__all__ = ["Point", "Polygon", "EDGE_TOLERANCE", "parse_wkt_polygon", "contains", "on_edge", "centroid",
           "distance_to_polygon"]

Point = tuple[float, float]
Polygon = tuple[Point, ...]

EDGE_TOLERANCE = 1e-9  # metres: closer than this to an edge counts as on it
_POLY = re.compile(r"^\s*POLYGON\s*\(\((.*)\)\)\s*$", re.I)


def parse_wkt_polygon(text: str) -> Polygon:
    """The outer ring of a WKT POLYGON, without the repeated closing corner."""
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


def on_edge(poly: Polygon, x: float, y: float) -> bool:
    """Whether (x, y) lies on an edge or a corner of `poly` (within EDGE_TOLERANCE metres)."""
    n = len(poly)
    tol = EDGE_TOLERANCE
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        if min(x1, x2) - tol <= x <= max(x1, x2) + tol and min(y1, y2) - tol <= y <= max(y1, y2) + tol \
                and _on_line(x1, y1, x2, y2, x, y):
            return True
    return False


def _on_line(x1: float, y1: float, x2: float, y2: float, x: float, y: float) -> bool:
    length = math.hypot(x2 - x1, y2 - y1)
    if length == 0.0:
        return math.hypot(x - x1, y - y1) < EDGE_TOLERANCE
    return abs((x2 - x1) * (y - y1) - (y2 - y1) * (x - x1)) / length < EDGE_TOLERANCE


def contains(poly: Polygon, x: float, y: float) -> bool:
    """The closed polygon holds (x, y): on an edge counts as inside (the module's rule)."""
    n = len(poly)
    if n < 3:
        return False
    if on_edge(poly, x, y):
        return True
    inside = False
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def centroid(poly: Polygon) -> Point:
    """The mean of the corners (what labels and default positions use; not the area centroid)."""
    n = len(poly)
    return (sum(p[0] for p in poly) / n, sum(p[1] for p in poly) / n)


def distance_to_polygon(poly: Polygon, x: float, y: float) -> float:
    """0 inside (edges included), else the distance to the nearest edge."""
    if len(poly) < 3 or contains(poly, x, y):
        return 0.0
    best = math.inf
    for i in range(len(poly)):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % len(poly)]
        dx, dy = x2 - x1, y2 - y1
        f = 0.0 if dx == dy == 0 else max(0.0, min(1.0, ((x - x1) * dx + (y - y1) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(x - x1 - f * dx, y - y1 - f * dy))
    return best
