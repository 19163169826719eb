"""Pictures of the explicit model (the paper's Figures 3, 6 and 10) and of plans over it (Figures 5
and 8). Pure OpenCV on numpy arrays: no GUI, no bus; `save_png` is the only file I/O.

    model = merge_databases(core.ondemand(r) for r in core.robots())   # every place of a site
    for view in site_views(model):                                     # outdoors, then each floor
        out = render_view(model, view)
        draw_plans(out, model, [plan_track(first.behaviors), plan_track(again.behaviors)], blocked=("road3",))
        save_png(f"{view.name}.png", out.image)

Places are filled by their boundary (WKT) in the colour of their class, container places (rooms made
of leaf areas, floors, buildings) are outlined, objects are markers (doors coloured by their state),
elevators are boxes with a car drawn on every floor of their building. A plan is the polyline through
the centroids of the places its behaviors visit; an elevator ride is a ring at the elevator with
the floors it joins. North is up; the scale is the same in x and y.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import cv2
import numpy as np

from schemas.messages import ObjectInfo, OnDemandDatabase, PlaceInfo
from services.domain.geometry import centroid, contains

__all__ = ["SiteModel", "View", "Frame", "Rendered", "PlanTrack", "merge_databases", "site_views",
           "render_view", "plan_track", "draw_plans", "tile", "save_png", "place_colour", "TRACK_COLOURS",
           "centroid_of"]

BGR = tuple[int, int, int]
# Fill colours by class (BGR), most specific first: the first class of a place found here wins.
CLASS_COLOURS: dict[str, BGR] = {
    "FreightElevator": (60, 60, 200), "PassengerElevator": (90, 90, 230), "Elevator": (90, 90, 230),
    "Doorway": (40, 190, 250), "Stairs": (150, 110, 170), "Corridor": (225, 225, 235),
    "Restroom": (230, 200, 150), "Laboratory": (175, 215, 150), "Office": (150, 200, 235),
    "MeetingRoom": (200, 170, 220), "Cafe": (120, 180, 240), "Room": (190, 210, 190),
    "Road": (130, 130, 130), "Sidewalk": (185, 200, 205), "Crosswalk": (245, 245, 245),
    "ParkingLot": (160, 175, 160), "Building": (110, 140, 170), "Floor": (240, 240, 240),
    "Outdoor": (215, 235, 215),
}
DOOR_STATE: dict[str | None, BGR] = {"open": (40, 160, 40), "closed": (30, 30, 210), "ajar": (0, 170, 240)}
TRACK_COLOURS: tuple[BGR, ...] = ((200, 90, 20), (0, 120, 255), (150, 40, 150), (40, 140, 40))
OBJECT_COLOUR: BGR = (60, 60, 60)
BLOCKED: BGR = (0, 0, 220)
BACKGROUND: BGR = (255, 255, 255)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_TITLE_H, _LEGEND_H, _MARGIN = 24, 20, 10


@dataclasses.dataclass(frozen=True, kw_only=True)
class SiteModel:
    """Every place and object one picture may show (the union of on-demand databases)."""

    places: tuple[PlaceInfo, ...]
    objects: tuple[ObjectInfo, ...] = ()
    connections: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_name", {p.name: p for p in self.places})

    def place(self, name: str) -> PlaceInfo | None:
        by_name: dict[str, PlaceInfo] = self._by_name  # type: ignore[attr-defined]
        return by_name.get(name)

    def shape(self, name: str) -> tuple[tuple[float, float], ...]:
        p = self.place(name)
        return _shape(p) if p is not None else ()

    def ancestors(self, name: str) -> tuple[str, ...]:
        """Places `name` is inside of, nearest first (asserted isInsideOf, followed upwards)."""
        out: list[str] = []
        me = self.place(name)
        stack = list(me.inside) if me is not None else []
        while stack:
            a = stack.pop(0)
            if a not in out:
                out.append(a)
                p = self.place(a)
                stack.extend(p.inside if p else ())
        return tuple(out)


def merge_databases(dbs: Iterable[OnDemandDatabase]) -> SiteModel:
    """One model from several robots' databases (a place or object seen twice is kept once)."""
    places: dict[str, PlaceInfo] = {}
    objects: dict[str, ObjectInfo] = {}
    conns: set[tuple[str, str]] = set()
    for db in dbs:
        places.update((p.name, p) for p in db.places)
        objects.update((o.name, o) for o in db.objects)
        conns.update(db.connections)
    return SiteModel(places=tuple(places[k] for k in sorted(places)),
                     objects=tuple(objects[k] for k in sorted(objects)), connections=tuple(sorted(conns)))


@dataclasses.dataclass(frozen=True, kw_only=True)
class View:
    name: str  # file-name safe: "outdoor", "building1-floor2"
    title: str
    places: tuple[str, ...]  # filled (leaf places, elevators)
    outlines: tuple[str, ...]  # outlined (containers)
    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax in metres


def _has(p: PlaceInfo, cls: str) -> bool:
    return any(c == cls or c.endswith(cls) for c in p.classes)


def _bbox(polys: Iterable[Sequence[tuple[float, float]]]) -> tuple[float, float, float, float]:
    pts = [pt for poly in polys for pt in poly]
    if not pts:
        return (0.0, 0.0, 1.0, 1.0)
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    return (min(xs), min(ys), max(xs), max(ys))


def _shape(p: PlaceInfo) -> tuple[tuple[float, float], ...]:
    if p.boundary:
        return p.boundary
    if p.x is not None and p.y is not None:  # no boundary: a 1 m square at the position
        return ((p.x - .5, p.y - .5), (p.x + .5, p.y - .5), (p.x + .5, p.y + .5), (p.x - .5, p.y + .5))
    return ()


def site_views(model: SiteModel) -> tuple[View, ...]:
    """Outdoors (with building footprints) first, then each floor of each building, in name order."""
    views: list[View] = []
    leaves = [p for p in model.places if p.is_leaf and _shape(p)]
    floors = [p for p in model.places if _has(p, "Floor")]
    on_floor = {f.name: [p.name for p in leaves if f.name in model.ancestors(p.name)] for f in floors}
    placed = {n for names in on_floor.values() for n in names}
    for out in (p for p in model.places if _has(p, "Outdoor")):
        inside = [p.name for p in leaves if out.name in model.ancestors(p.name)]
        top = [p.name for p in leaves if not p.inside and p.name not in inside]  # leaf buildings
        footprints = tuple(p.name for p in model.places if _has(p, "Building") and not p.is_leaf)
        shapes = [model.shape(n) for n in (*inside, *top, *footprints)]
        views.append(View(name=out.name, title=f"{out.name} (outdoors)", places=(*top, *inside),
                          outlines=footprints, bounds=_bbox([out.boundary or (), *shapes])))
        placed |= {*inside, *top}
    for f in sorted(floors, key=lambda p: (p.inside, p.floor or 0, p.name)):
        building = f.inside[0] if f.inside else ""
        lifts = [p.name for p in leaves if _has(p, "Elevator") and building in model.ancestors(p.name)
                 and p.name not in on_floor[f.name]]
        rooms = tuple(p.name for p in model.places if not p.is_leaf and f.name in model.ancestors(p.name))
        names = (*on_floor[f.name], *lifts)
        shapes = [f.boundary, *(model.shape(n) for n in names)]
        views.append(View(name=f"{building}-{f.name}" if building else f.name,
                          title=f"{building} {f.name} (level {f.floor})", places=names,
                          outlines=(f.name, *rooms), bounds=_bbox(shapes)))
        placed |= set(lifts)
    rest = [p.name for p in leaves if p.name not in placed]
    if rest and not views:
        views.append(View(name="site", title="site", places=tuple(rest), outlines=(),
                          bounds=_bbox(model.shape(n) for n in rest)))
    return tuple(views)


@dataclasses.dataclass(frozen=True)
class Frame:
    """World (metres, y north) to pixel (column, row) of one rendered view."""

    xmin: float
    ymax: float
    scale: float  # pixels per metre
    top: int  # pixel row of ymax

    def px(self, x: float, y: float) -> tuple[int, int]:
        return (int(round(_MARGIN + (x - self.xmin) * self.scale)), int(round(self.top + (self.ymax - y) * self.scale)))

    def poly(self, pts: Sequence[tuple[float, float]]) -> np.ndarray:
        return np.array([self.px(x, y) for x, y in pts], dtype=np.int32)


@dataclasses.dataclass(frozen=True)
class Rendered:
    view: View
    frame: Frame
    image: np.ndarray  # H x W x 3, BGR, uint8
    colours: dict[str, BGR]  # fill colour of every filled place


def place_colour(model: SiteModel, p: PlaceInfo) -> BGR:
    """The class colour of a place; a bare LeafPlace takes its container's (a room's leaf areas)."""
    for cand in (p, *(model.place(a) for a in model.ancestors(p.name))):
        if cand is None:
            continue
        for cls, colour in CLASS_COLOURS.items():
            if _has(cand, cls):
                return colour
    digest = hashlib.sha256((p.classes[0] if p.classes else p.name).encode()).digest()
    return (120 + digest[0] % 120, 120 + digest[1] % 120, 120 + digest[2] % 120)


def centroid_of(p: PlaceInfo) -> tuple[float, float]:
    shape = _shape(p)
    if p.x is not None and p.y is not None and (not shape or contains(shape, p.x, p.y)):
        return (p.x, p.y)
    return centroid(shape)


def _text(img: np.ndarray, s: str, org: tuple[int, int], scale: float, colour: BGR = (30, 30, 30),
          centre: bool = False, thick: int = 1) -> None:
    if centre:
        (w, h), _ = cv2.getTextSize(s, _FONT, scale, thick)
        org = (org[0] - w // 2, org[1] + h // 2)
    cv2.putText(img, s, org, _FONT, scale, colour, thick, cv2.LINE_AA)


def render_view(model: SiteModel, view: View, *, scale: float = 12.0, labels: bool = True,
                objects: bool = True, legend: bool = True, max_width: int = 1400) -> Rendered:
    """Draw one view: filled leaf places, outlined containers, objects, labels, title and legend."""
    xmin, ymin, xmax, ymax = view.bounds
    scale = min(scale, (max_width - 2 * _MARGIN) / max(xmax - xmin, 1e-6))
    frame = Frame(xmin, ymax, scale, _TITLE_H + _MARGIN)
    w = int(math.ceil((xmax - xmin) * scale)) + 2 * _MARGIN + 1
    h = frame.top + int(math.ceil((ymax - ymin) * scale)) + _MARGIN + 1 + (_LEGEND_H if legend else 0)
    img = np.full((h, w, 3), BACKGROUND, np.uint8)
    for name in view.outlines:  # building footprints outdoors, floor plates indoors
        p = model.place(name)
        if p is not None and _shape(p) and (_has(p, "Building") or _has(p, "Floor")):
            cv2.fillPoly(img, [frame.poly(_shape(p))], place_colour(model, p) if _has(p, "Building") else (245, 245, 245))
    colours: dict[str, BGR] = {}
    for name in view.places:
        p = model.place(name)
        if p is None:
            continue
        colour = place_colour(model, p)
        colours[name] = colour
        poly = frame.poly(_shape(p))
        cv2.fillPoly(img, [poly], colour)
        cv2.polylines(img, [poly], True, (90, 90, 90), 1, cv2.LINE_8)
        if _has(p, "Elevator"):  # a car inside the shaft
            x0, y0, x1, y1 = _bbox([_shape(p)])
            dx, dy = (x1 - x0) * 0.15, (y1 - y0) * 0.15
            cv2.rectangle(img, frame.px(x0 + dx, y1 - dy), frame.px(x1 - dx, y0 + dy), (255, 255, 255), 1)
        if p.blocked:
            _mark_blocked(img, frame, p)
    for name in view.outlines:
        p = model.place(name)
        if p is not None and _shape(p):
            cv2.polylines(img, [frame.poly(_shape(p))], True, (40, 40, 40), 2 if _has(p, "Building") else 1, cv2.LINE_AA)
    shown = set(view.places)
    if objects:
        for o in model.objects:
            if o.inside in shown and o.x is not None and o.y is not None:
                _object(img, frame, o)
    if labels:
        for name in view.places:
            p = model.place(name)
            if p is None or _has(p, "Doorway") or (p.boundary and _pixel_width(frame, p) < 34):
                continue
            _text(img, name, frame.px(*centroid_of(p)), 0.3, centre=True)
        for name in view.outlines:  # rooms made of leaf areas: their name at the top-left corner
            p = model.place(name)
            if p is None or not p.boundary or _has(p, "Floor"):
                continue
            if _has(p, "Building"):
                _text(img, name, frame.px(*centroid_of(p)), 0.45, (255, 255, 255), centre=True)
            else:
                x0, _y0, _x1, y1 = _bbox([p.boundary])
                cx, cy = frame.px(x0, y1)
                _text(img, name, (cx + 2, cy + 9), 0.28, (80, 30, 30))
    _text(img, view.title, (_MARGIN, 17), 0.5, thick=1)
    _text(img, f"{10 * scale:.0f} px = 10 m", (w - 110, 17), 0.35)
    if legend:
        _legend(img, model, view, h - _LEGEND_H + 14)
    return Rendered(view, frame, img, colours)


def _pixel_width(frame: Frame, p: PlaceInfo) -> float:
    x0, _, x1, _ = _bbox([p.boundary])
    return (x1 - x0) * frame.scale


def _mark_blocked(img: np.ndarray, frame: Frame, p: PlaceInfo) -> None:
    x0, y0, x1, y1 = _bbox([_shape(p)])
    a, b = frame.px(x0, y1), frame.px(x1, y0)
    cv2.line(img, a, b, BLOCKED, 3, cv2.LINE_AA)
    cv2.line(img, (a[0], b[1]), (b[0], a[1]), BLOCKED, 3, cv2.LINE_AA)
    _text(img, "blocked", frame.px(*centroid_of(p)), 0.35, BLOCKED, centre=True)


def _object(img: np.ndarray, frame: Frame, o: ObjectInfo) -> None:
    c = frame.px(o.x or 0.0, o.y or 0.0)
    if any(k.endswith("Door") or k == "Gate" for k in o.classes):
        colour = DOOR_STATE.get(o.state, (0, 200, 255))
        cv2.rectangle(img, (c[0] - 3, c[1] - 3), (c[0] + 3, c[1] + 3), colour, -1)
    elif any("Button" in k for k in o.classes):
        cv2.drawMarker(img, c, (120, 0, 120), cv2.MARKER_TRIANGLE_UP, 7, 1)
    else:
        cv2.circle(img, c, 3, OBJECT_COLOUR, -1, cv2.LINE_AA)


def _legend(img: np.ndarray, model: SiteModel, view: View, row: int) -> None:
    seen: dict[str, BGR] = {}
    for name in view.places:
        p = model.place(name)
        if p is None:
            continue
        colour = place_colour(model, p)
        cls = next((c for c in CLASS_COLOURS if CLASS_COLOURS[c] == colour), p.classes[0] if p.classes else "?")
        seen.setdefault(cls, colour)
    items = [*seen.items(), ("door open", DOOR_STATE["open"]), ("door closed", DOOR_STATE["closed"]),
             ("object", OBJECT_COLOUR)]
    x = _MARGIN
    for label, colour in items:
        if x > img.shape[1] - 60:
            break
        cv2.rectangle(img, (x, row - 8), (x + 10, row + 1), colour, -1)
        cv2.rectangle(img, (x, row - 8), (x + 10, row + 1), (90, 90, 90), 1)
        _text(img, label, (x + 13, row), 0.32)
        x += 20 + cv2.getTextSize(label, _FONT, 0.32, 1)[0][0]


# ------------------------------------------------------------------------------------------ plans


@dataclasses.dataclass(frozen=True)
class PlanTrack:
    places: tuple[str, ...]  # the places visited, in order, consecutive repeats removed
    rides: tuple[tuple[str, str, str], ...] = ()  # (place before, elevator, place after)
    label: str = ""


def plan_track(behaviors: Iterable[Sequence[str]], label: str = "") -> PlanTrack:
    """The place sequence of a behavior sequence (a PlanReply's or BehaviorSequence's `behaviors`)."""
    seq: list[str] = []
    rides: list[tuple[str, str, str]] = []
    for b in behaviors:
        name, args = b[0], tuple(b[2:])  # b[1] is the robot
        if name == "goto_place" and len(args) >= 2:
            hops = [args[0], args[1]]
        elif name == "goto_place_through_doorway" and len(args) >= 3:
            hops = [args[0], args[2], args[1]]
        elif name == "move_floor_using_elevator" and len(args) >= 5:
            hops = [args[0], args[2], args[4], args[3], args[1]]
            rides.append((args[2], args[4], args[3]))
        elif name in ("inspect_place", "check") and args:
            hops = [args[0]]
        else:
            hops = []
        for h in hops:
            if not seq or seq[-1] != h:
                seq.append(h)
    return PlanTrack(tuple(seq), tuple(rides), label)


def draw_plans(out: Rendered, model: SiteModel, tracks: Sequence[PlanTrack], *,
               colours: Sequence[BGR] = TRACK_COLOURS, blocked: Iterable[str] = ()) -> set[str]:
    """Overlay tracks on a rendered view (in place); returns the places of the view they touch."""
    img, frame, shown = out.image, out.frame, set(out.view.places)
    lifts = {n for n in shown if (p := model.place(n)) is not None and _has(p, "Elevator")}
    touched: set[str] = set()
    for name in blocked:
        p = model.place(name)
        if p is not None and name in shown:
            _mark_blocked(img, frame, p)
    for i, track in enumerate(tracks):
        colour = colours[i % len(colours)]
        off = 2 * i  # later tracks a little offset, so that shared legs show both colours
        pts = {n: (c[0] + off, c[1] + off) for n in track.places
               if (p := model.place(n)) is not None for c in [frame.px(*centroid_of(p))]}

        def here(n: str) -> bool:
            return n in shown and n not in lifts

        for a, b in zip(track.places, track.places[1:], strict=False):
            if a not in pts or b not in pts:
                continue
            # a leg to or from an elevator is drawn only on the floor of its other end
            if (a in lifts and here(b)) or (b in lifts and here(a)) or (here(a) or here(b)) and not {a, b} & lifts:
                cv2.line(img, pts[a], pts[b], colour, 3, cv2.LINE_AA)
                touched |= {a, b} & shown
        for n in track.places:
            if n in pts and n in touched:
                cv2.circle(img, pts[n], 4, colour, -1, cv2.LINE_AA)
        for before, lift, after in track.rides:
            if lift in shown and (here(before) or here(after)):
                other = model.place(after if here(before) else before)
                c = pts.get(lift, frame.px(*centroid_of(model.place(lift))))  # type: ignore[arg-type]
                cv2.circle(img, c, 9, colour, 2, cv2.LINE_AA)
                _text(img, f"lift to level {other.floor if other else '?'}", (c[0] + 11, c[1] - 6 + 12 * i), 0.35, colour)
        ends = [n for n in (track.places[:1] + track.places[-1:]) if n in pts and here(n)]
        for j, n in enumerate(ends):
            cv2.drawMarker(img, pts[n], colour, cv2.MARKER_STAR if j == 0 else cv2.MARKER_SQUARE, 14, 2)
        if track.label:
            _text(img, track.label, (_MARGIN + 230 + 260 * i, 17), 0.4, colour)
    return touched


def tile(images: Sequence[np.ndarray], *, gap: int = 6) -> np.ndarray:
    """Stack images vertically on a white sheet, left-aligned."""
    width = max(i.shape[1] for i in images)
    height = sum(i.shape[0] for i in images) + gap * (len(images) - 1)
    sheet = np.full((height, width, 3), BACKGROUND, np.uint8)
    row = 0
    for im in images:
        sheet[row:row + im.shape[0], :im.shape[1]] = im
        row += im.shape[0] + gap
    return sheet


def save_png(path: str | Path, image: np.ndarray) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise OSError(f"could not write {path}")
    return path
