"""Renders of the paper site contain its places (pixels at centroids, areas), objects and plans."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from schemas.messages import PlaceInfo
from services.viz.render import (
    BACKGROUND,
    BLOCKED,
    DOOR_STATE,
    TRACK_COLOURS,
    SiteModel,
    centroid_of,
    draw_plans,
    place_colour,
    plan_track,
    render_view,
    site_views,
)
from tosmnav.scenarios import LISTING_1, SCENARIOS


def _view(model: SiteModel, name: str) -> Any:
    return next(v for v in site_views(model) if v.name == name)


def _px(image: np.ndarray, xy: tuple[int, int]) -> tuple[int, int, int]:
    return tuple(int(c) for c in image[xy[1], xy[0]])  # type: ignore[return-value]


def test_views_cover_every_leaf_place_once_elevators_on_every_floor(paper_model: SiteModel) -> None:
    views = site_views(paper_model)
    assert [v.name for v in views] == ["outdoor1", "building1-floor1", "building1-floor2", "building1-floor3"]
    leaves = {p.name for p in paper_model.places if p.is_leaf}
    seen: dict[str, int] = {}
    for v in views:
        for n in v.places:
            seen[n] = seen.get(n, 0) + 1
    assert set(seen) == leaves
    assert {n for n, k in seen.items() if k > 1} == {"elevator1", "elevator2"}
    assert seen["elevator2"] == 3
    floor2 = _view(paper_model, "building1-floor2")
    assert "corridor21" in floor2.places and "corridor11" not in floor2.places and "road3" not in floor2.places


@pytest.mark.parametrize("name", ["outdoor1", "building1-floor1", "building1-floor2", "building1-floor3"])
def test_every_place_has_its_class_colour_at_its_centroid(paper_model: SiteModel, name: str) -> None:
    view = _view(paper_model, name)
    out = render_view(paper_model, view, labels=False, objects=False)
    xmin, _ymin, _xmax, ymax = view.bounds
    assert out.frame.px(xmin, ymax) == (10, out.frame.top)  # the corner of the bounds is the map's corner
    wrong = []
    for n in view.places:
        p = paper_model.place(n)
        assert p is not None
        got = _px(out.image, out.frame.px(*centroid_of(p)))
        if got != place_colour(paper_model, p):
            wrong.append((n, got))
    assert not wrong
    assert len(set(out.colours.values())) >= 5  # classes are told apart


def test_with_labels_and_objects_most_of_each_place_keeps_its_colour(paper_model: SiteModel) -> None:
    view = _view(paper_model, "building1-floor1")
    out = render_view(paper_model, view)
    for n in view.places:
        p = paper_model.place(n)
        assert p is not None
        mask = np.zeros(out.image.shape[:2], np.uint8)
        cv2.fillPoly(mask, [out.frame.poly(p.boundary)], 255)
        inner = cv2.erode(mask, np.ones((3, 3), np.uint8))
        inside = out.image[inner > 0]
        if len(inside) < 50 or "Doorway" in p.classes:
            continue  # a doorway is mostly its door's marker
        share = float(np.mean(np.all(inside == place_colour(paper_model, p), axis=1)))
        assert share > 0.6, (n, share)


def _place(model: SiteModel, name: str) -> PlaceInfo:
    p = model.place(name)
    assert p is not None, f"{name} is not in the model"
    return p


def test_a_place_missing_from_the_model_is_missing_from_the_picture(paper_model: SiteModel) -> None:
    view = _view(paper_model, "building1-floor1")
    without = SiteModel(places=tuple(p for p in paper_model.places if p.name != "corridor11"),
                        objects=paper_model.objects)
    out = render_view(without, view, labels=False, objects=False)
    c11 = paper_model.place("corridor11")
    assert c11 is not None
    assert _px(out.image, out.frame.px(*centroid_of(c11))) in (BACKGROUND, (245, 245, 245))


def test_doors_are_drawn_in_their_state_colour_and_blocked_places_crossed(paper_model: SiteModel) -> None:
    view = _view(paper_model, "building1-floor1")
    door = next(o for o in paper_model.objects if o.name == "automaticdoor114")
    assert door.x is not None and door.y is not None
    out = render_view(paper_model, view, labels=False)
    assert _px(out.image, out.frame.px(door.x, door.y)) == DOOR_STATE[door.state]
    c14 = paper_model.place("corridor14")
    assert c14 is not None
    blocked = SiteModel(places=tuple(dataclasses.replace(p, blocked=True) if p.name == "corridor14" else p
                                     for p in paper_model.places))
    out = render_view(blocked, view, labels=False, objects=False)
    xs, ys = [q[0] for q in c14.boundary], [q[1] for q in c14.boundary]
    quarter = (min(xs) + (max(xs) - min(xs)) / 4, max(ys) - (max(ys) - min(ys)) / 4)  # on the diagonal
    assert _px(out.image, out.frame.px(*quarter)) == BLOCKED


def test_plan_track_of_listing_1() -> None:
    t = plan_track(LISTING_1)
    assert t.places == ("corridor11", "corridor14", "doorway114", "corridor17", "doorway121", "sidewalk1", "sidewalk2",
                        "sidewalk3", "sidewalk4", "doorway113", "elevator2", "doorway317", "corridor35", "corridor39",
                        "corridor31", "corridor32")
    assert t.rides == (("doorway113", "elevator2", "doorway317"),)


def test_overlay_draws_first_plan_and_replan_in_their_colours(paper_core: Any, paper_model: SiteModel) -> None:
    from schemas import ChangeKind, MapChange, MapUpdate
    from services.planner.core import PlannerCore

    sc = next(s for s in SCENARIOS if s.name == "delivery")
    pc = PlannerCore(ondemand=paper_core.ondemand)
    first = pc.plan(sc.request)
    paper_core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),)))
    try:
        again = pc.plan(dataclasses.replace(sc.request, start=sc.replan_from, pickup=None))
    finally:
        paper_core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_CLEARED, subject="road3"),)))
    t1, t2 = plan_track(first.behaviors), plan_track(again.behaviors)
    assert "road3" in t1.places and "road3" not in t2.places
    view = _view(paper_model, "outdoor1")
    base = render_view(paper_model, view, labels=False, objects=False)
    out = render_view(paper_model, view, labels=False, objects=False)
    touched = draw_plans(out, paper_model, [t1, t2], blocked=("road3",))
    outdoors = set(view.places)
    assert touched == (set(t1.places) | set(t2.places)) & outdoors
    only1 = (set(t1.places) - set(t2.places)) & outdoors
    only2 = (set(t2.places) - set(t1.places)) & outdoors
    assert only1 and only2
    for n in only1:
        assert _px(out.image, out.frame.px(*centroid_of(_place(paper_model, n)))) == TRACK_COLOURS[0], n
    for n in only2:
        x, y = out.frame.px(*centroid_of(_place(paper_model, n)))
        assert _px(out.image, (x + 2, y + 2)) == TRACK_COLOURS[1], n  # the re-plan is offset by 2 px
    for n in ("parkinglot3", "sidewalk15", "road13"):  # on neither plan: as the base map
        xy = out.frame.px(*centroid_of(_place(paper_model, n)))
        assert _px(out.image, xy) == _px(base.image, xy), n
    floor2 = render_view(paper_model, _view(paper_model, "building1-floor2"), labels=False)
    assert draw_plans(floor2, paper_model, [t1, t2]) == set()  # the ride passes floor 2 without a stop


def test_render_command_writes_small_pngs_of_the_touched_views(tmp_path: Path) -> None:
    from tosmnav.cli import main

    assert main(["render", "--out", str(tmp_path), "--plan", "delivery", "--plan", "skku-coffee"]) == 0
    files = {p.name: p for p in tmp_path.glob("*.png")}
    assert set(files) == {"paper-map.png", "delivery.png", "skku-coffee.png"}
    for p in files.values():
        assert p.stat().st_size < 300 * 1024, p
    sheet = cv2.imread(str(files["delivery.png"]))
    full = cv2.imread(str(files["paper-map.png"]))
    assert sheet is not None and full is not None
    assert 0 < sheet.shape[0] < full.shape[0]  # outdoors, floor 1 and floor 3; not floor 2


def test_readme_pictures_are_committed_small() -> None:
    img = Path(__file__).parents[2] / "docs" / "img"
    pngs = sorted(img.glob("*.png"))
    assert pngs, "run: tosmnav render --out docs/img --plan delivery --plan skku-coffee"
    for p in pngs:
        assert p.stat().st_size < 300 * 1024, p
