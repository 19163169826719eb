"""The explicit model as the page draws it, and the selectable lists of the task form.

The map is the union of every robot's on-demand database (as the renderer draws it), cut into
the renderer's views: outdoors first, then each floor of each building. A place carries its
boundary, its class colour, whether it is blocked, and its centroid (where plans and robots
without a pose are drawn); an object its position, classes, and for doors state and material.

The lists offer only what the chosen robot can do: goals and pickups among its working places
(Rule 1's inferred `canWorkingAt`, no doorways or elevators, which are ways, not ends), stuff it
could reach (Stuff inside one of those places), regions holding any of them. "Any robot" offers the
union, and the fleet dispatcher picks a robot that can.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from schemas.messages import ObjectInfo, OnDemandDatabase, PlaceInfo
from services.domain.taxonomy import is_a
from services.viz.render import SiteModel, centroid_of, merge_databases, place_colour, plan_track, site_views

__all__ = ["site_model", "map_json", "robot_json", "options", "plan_places", "view_of_place"]


def site_model(dbs: Iterable[OnDemandDatabase]) -> SiteModel:
    return merge_databases(dbs)


def _hex(bgr: tuple[int, int, int]) -> str:
    b, g, r = bgr
    return f"#{r:02x}{g:02x}{b:02x}"


def _place(model: SiteModel, p: PlaceInfo) -> dict[str, Any]:
    cx, cy = centroid_of(p) if (p.boundary or p.x is not None) else (None, None)
    return {"name": p.name, "classes": list(p.classes), "leaf": p.is_leaf, "floor": p.floor,
            "boundary": [list(pt) for pt in p.boundary], "centroid": None if cx is None else [cx, cy],
            "colour": _hex(place_colour(model, p)), "blocked": p.blocked,
            "elevator": is_a(p.classes, "Elevator"), "doorway": is_a(p.classes, "Doorway"),
            "inside": list(p.inside)}


def _object(o: ObjectInfo) -> dict[str, Any]:
    return {"name": o.name, "classes": list(o.classes), "inside": o.inside, "x": o.x, "y": o.y,
            "door": is_a(o.classes, "Door"), "state": o.state.value if o.state else None,
            "material": o.material, "stuff": is_a(o.classes, "Stuff")}


def view_of_place(model: SiteModel) -> dict[str, str]:
    """Each filled place's view (the first that shows it: an elevator is shown on every floor)."""
    out: dict[str, str] = {}
    for v in site_views(model):
        for name in v.places:
            out.setdefault(name, v.name)
    return out


def map_json(model: SiteModel, revision: int) -> dict[str, Any]:
    """Views (outdoors, then floors), each with its places, outlines, objects and bounds."""
    views = []
    for v in site_views(model):
        shown = set(v.places)
        objs = [_object(o) for o in model.objects if o.inside in shown and o.x is not None and o.y is not None]
        views.append({"name": v.name, "title": v.title, "bounds": list(v.bounds),
                      "places": [_place(model, p) for n in v.places if (p := model.place(n)) is not None],
                      "outlines": [_place(model, p) for n in v.outlines if (p := model.place(n)) is not None],
                      "objects": objs})
    return {"revision": revision, "views": views}


def plan_places(behaviors: Iterable[Iterable[str]]) -> list[str]:
    """The places a behavior sequence visits, in order (what the page draws as the plan)."""
    return list(plan_track([tuple(b) for b in behaviors]).places)


def robot_json(db: OnDemandDatabase) -> dict[str, Any]:
    return {"name": db.robot, "kind": list(db.robot_classes), "velocity": db.velocity,
            "footprint": db.footprint, "has_manipulator": db.has_manipulator, "located_at": db.located_at}


def _ends(db: OnDemandDatabase) -> list[str]:
    by_name = {p.name: p for p in db.places}
    return [n for n in db.can_working_at
            if (p := by_name.get(n)) is not None and not is_a(p.classes, "Doorway") and not is_a(p.classes, "Elevator")]


def options(dbs: Mapping[str, OnDemandDatabase], robot: str = "") -> dict[str, Any]:
    """The form's lists for one robot (or, with robot "", for any robot of the site)."""
    chosen = [dbs[robot]] if robot else [dbs[r] for r in sorted(dbs)]
    goals: set[str] = set()
    stuff: set[str] = set()
    regions: set[str] = set()
    for db in chosen:
        ends = set(_ends(db))
        goals |= ends
        stuff |= {o.name for o in db.objects if is_a(o.classes, "Stuff") and o.inside in set(db.can_working_at)}
        parents: dict[str, tuple[str, ...]] = {p.name: p.inside for p in db.places}
        for leaf in ends:
            stack = list(parents.get(leaf, ()))
            while stack:
                r = stack.pop()
                if r not in regions:
                    regions.add(r)
                    stack.extend(parents.get(r, ()))
    return {"robot": robot, "tasks": ["guidance", "delivery", "surveillance", "patrol"],
            "goals": sorted(goals), "pickups": sorted(goals), "places": sorted(goals),
            "stuff": sorted(stuff), "regions": sorted(regions)}
