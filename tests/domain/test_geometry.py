"""The one boundary rule: a closed polygon (edges and corners inside), with its edge cases."""

from __future__ import annotations

import pytest

from services.domain.geometry import (
    EDGE_TOLERANCE,
    centroid,
    contains,
    distance_to_polygon,
    on_edge,
    parse_wkt_polygon,
)

SQUARE = ((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0))
L_SHAPE = ((0.0, 0.0), (4.0, 0.0), (4.0, 1.0), (1.0, 1.0), (1.0, 4.0), (0.0, 4.0))


@pytest.mark.parametrize(("x", "y"), [(10.0, 5.0), (0.0, 5.0), (5.0, 0.0), (5.0, 10.0)])
def test_every_edge_of_the_square_is_inside(x: float, y: float) -> None:
    assert contains(SQUARE, x, y) and on_edge(SQUARE, x, y)


@pytest.mark.parametrize("corner", SQUARE)
def test_corners_are_inside(corner: tuple[float, float]) -> None:
    assert contains(SQUARE, *corner)


def test_interior_exterior_and_tolerance() -> None:
    assert contains(SQUARE, 5.0, 5.0) and not on_edge(SQUARE, 5.0, 5.0)
    assert not contains(SQUARE, 10.0 + 10 * EDGE_TOLERANCE, 5.0)
    assert contains(SQUARE, 10.0 + EDGE_TOLERANCE / 10, 5.0)  # closer than the tolerance: on the edge
    assert not contains(SQUARE, -0.001, -0.001)


def test_a_shared_edge_belongs_to_both_places() -> None:
    east = ((10.0, 0.0), (20.0, 0.0), (20.0, 10.0), (10.0, 10.0))
    assert contains(SQUARE, 10.0, 3.0) and contains(east, 10.0, 3.0)


def test_concave_polygon() -> None:
    assert contains(L_SHAPE, 0.5, 3.0) and contains(L_SHAPE, 3.0, 0.5)
    assert not contains(L_SHAPE, 2.0, 2.0)  # the notch
    assert contains(L_SHAPE, 2.0, 1.0)  # the notch's edge
    assert contains(L_SHAPE, 1.0, 1.0)  # the reflex corner


def test_degenerate_polygons_hold_nothing() -> None:
    assert not contains((), 0.0, 0.0)
    assert not contains(((0.0, 0.0), (1.0, 1.0)), 0.5, 0.5)


def test_distance_is_zero_inside_and_on_edges() -> None:
    assert distance_to_polygon(SQUARE, 5.0, 5.0) == 0.0
    assert distance_to_polygon(SQUARE, 10.0, 5.0) == 0.0
    assert distance_to_polygon(SQUARE, 13.0, 14.0) == pytest.approx(5.0)


def test_wkt() -> None:
    poly = parse_wkt_polygon("POLYGON((0 0, 10 0, 10 10, 0 10, 0 0))")
    assert poly == SQUARE and centroid(poly) == (5.0, 5.0)
    for bad in ("POINT(1 2)", "POLYGON((0 0, 1 1))", "POLYGON((0 0, 1, 2 2))"):
        with pytest.raises(ValueError):
            parse_wkt_polygon(bad)
