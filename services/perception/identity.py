"""Identity: confirmed tracks against the known objects of the map, producing `MapChange`s. Pure.

1. Tracks and known objects of the same class are paired by the Hungarian method on their ground
   distance, within a gate scaled to the object's size: the pair keeps the map's ID, and the map
   position is updated only when the track is clearly elsewhere (OBJECT_MOVED).
2. A track left over may be a known object that was moved: a known object of its class, in the
   same place, that the camera looked at several times without ever finding it, takes the track
   (OBJECT_MOVED, keeping the ID).
3. Any other track is a new object (OBJECT_ADDED, with isInsideOf from the place boundaries).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping

import numpy as np
from scipy.optimize import linear_sum_assignment

from schemas.messages import ChangeKind, MapChange, ObjectInfo, PlaceInfo
from services.domain.objects import BY_NAME, size_radius

from .places import place_of

__all__ = ["TrackView", "IdentityConfig", "Reconciled", "reconcile", "known_objects", "new_name"]


@dataclasses.dataclass(frozen=True)
class TrackView:
    track: int
    object_class: str
    x: float
    y: float
    z: float
    sigma: float
    hits: int


@dataclasses.dataclass(frozen=True)
class IdentityConfig:
    min_hits: int = 3
    gate_min: float = 0.6
    gate_factor: float = 0.75
    move_min: float = 0.3
    absent_frames: int = 4  # looked at this often, never found: the object is not where the map says
    naive: bool = False  # the paper's pipeline: a fixed gate, no re-identification of moved objects


@dataclasses.dataclass(frozen=True)
class Reconciled:
    changes: tuple[MapChange, ...]
    names: Mapping[int, str]  # track -> map individual
    skipped: tuple[str, ...] = ()  # why some tracks gave no change (for the log)


def known_objects(objects: Iterable[ObjectInfo]) -> list[tuple[ObjectInfo, str]]:
    """Map objects perception can recognise, with their class (doors are handled apart)."""
    out = []
    for o in objects:
        cls = next((c for c in o.classes if c in BY_NAME), None)
        if cls is not None and o.x is not None and o.y is not None:
            out.append((o, cls))
    return out


def new_name(cls: str, place: str, taken: set[str]) -> str:
    n = 1
    while f"{cls.lower()}_{place}_{n}" in taken:
        n += 1
    return f"{cls.lower()}_{place}_{n}"


def _gate(cfg: IdentityConfig, cls: str) -> float:
    return cfg.gate_min if cfg.naive else max(cfg.gate_min, cfg.gate_factor * 2 * size_radius(cls))


def reconcile(tracks: Iterable[TrackView], objects: Iterable[ObjectInfo], places: Iterable[PlaceInfo], *,
              absent: Mapping[str, int] | None = None, taken: Iterable[str] = (),
              cfg: IdentityConfig | None = None) -> Reconciled:
    cfg = cfg or IdentityConfig()
    absent = absent or {}
    places = tuple(places)
    all_objects = tuple(objects)
    known = known_objects(all_objects)
    taken_names = {o.name for o in all_objects} | set(taken)
    cand = [t for t in tracks if t.hits >= cfg.min_hits]
    changes: list[MapChange] = []
    names: dict[int, str] = {}
    skipped: list[str] = []
    used: set[str] = set()

    def moved(t: TrackView, o: ObjectInfo) -> None:
        names[t.track] = o.name
        used.add(o.name)
        d = math.hypot(t.x - (o.x or 0.0), t.y - (o.y or 0.0))
        if d > max(cfg.move_min, 3 * t.sigma):
            place = place_of(places, t.x, t.y, t.z)
            if place is None:
                skipped.append(f"{o.name} seen at ({t.x:.2f}, {t.y:.2f}), inside no leaf place of the map")
                return
            changes.append(MapChange(kind=ChangeKind.OBJECT_MOVED, subject=o.name, place=place,
                                     x=round(t.x, 3), y=round(t.y, 3), z=round(t.z, 3)))

    if cand and known:
        cost = np.full((len(cand), len(known)), 1e6)
        for i, t in enumerate(cand):
            for j, (o, cls) in enumerate(known):
                if cls == t.object_class:
                    d = math.hypot(t.x - (o.x or 0.0), t.y - (o.y or 0.0))
                    if d <= _gate(cfg, cls):
                        cost[i, j] = d
        for i, j in zip(*linear_sum_assignment(cost), strict=True):
            if cost[i, j] < 1e6:
                moved(cand[i], known[j][0])
    rest = [t for t in cand if t.track not in names]
    if not cfg.naive:
        for t in list(rest):
            place = place_of(places, t.x, t.y, t.z)
            options = [(math.hypot(t.x - (o.x or 0.0), t.y - (o.y or 0.0)), o.name, o) for o, cls in known
                       if cls == t.object_class and o.name not in used and o.inside == place
                       and absent.get(o.name, 0) >= cfg.absent_frames]
            if options:
                moved(t, min(options, key=lambda x: (x[0], x[1]))[2])
                rest.remove(t)
    for t in rest:
        place = place_of(places, t.x, t.y, t.z)
        if place is None:
            skipped.append(f"a {t.object_class} at ({t.x:.2f}, {t.y:.2f}) is inside no leaf place of the map")
            continue
        name = new_name(t.object_class, place, taken_names)
        taken_names.add(name)
        names[t.track] = name
        changes.append(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=name, object_class=t.object_class, place=place,
                                 x=round(t.x, 3), y=round(t.y, 3), z=round(t.z, 3)))
    return Reconciled(changes=tuple(changes), names=names, skipped=tuple(skipped))
