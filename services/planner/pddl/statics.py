"""The statics of a planning model: the objects, facts and fluents every problem of the model
shares whatever the task (the robot, its usable places, their connections and distances).

A model's statics are computed once and held by the model itself (a model is a frozen value and
its statics a function of it), so they live exactly as long as the model, with no table of its
own; a model derived from its predecessor (`model.derive_model`) gets statics derived from the
predecessor's, rewriting only the places that changed.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model import PlanningModel

__all__ = ["Atom", "Statics", "statics_of", "derive_statics", "PREDICATES"]

Atom = tuple[str, ...]
_HELD = "_pddl_statics"  # the attribute of a PlanningModel that holds its statics once computed


@dataclass(frozen=True)
class Statics:
    objects: dict[str, str]
    init: frozenset[Atom]
    fluents: dict[Atom, float]


PREDICATES = frozenset({"canWorkingAt", "canGoThrough", "isConnectedTo"})  # all that `_place` writes


def _place(model: PlanningModel, p: str, init: set[Atom], fluents: dict[Atom, float]) -> None:
    r, places = model.robot, model.places
    init.add(("canWorkingAt", r, p))
    init.add(("canGoThrough", r, p))
    located = places[p].x is not None and places[p].y is not None
    for q in model.neighbours[p]:
        init.add(("isConnectedTo", p, q))
        if located and places[q].x is not None and places[q].y is not None:
            fluents[("distance", p, q)] = model.distance(p, q)


def _hold(model: PlanningModel, st: Statics) -> Statics:
    object.__setattr__(model, _HELD, st)  # a memo of a pure function of the frozen model
    return st


def statics_of(model: PlanningModel) -> Statics:
    """The part of every problem of `model` that does not depend on the task."""
    held: Statics | None = model.__dict__.get(_HELD)
    if held is not None:
        return held
    r = model.robot
    objects: dict[str, str] = {r: "robot"}
    init: set[Atom] = set()
    fluents: dict[Atom, float] = {("velocity", r): model.velocity}
    for p, kind in model.kind.items():
        objects[p] = kind
        _place(model, p, init, fluents)
    return _hold(model, Statics(objects=objects, init=frozenset(init), fluents=fluents))


def derive_statics(old: PlanningModel, model: PlanningModel, redo: frozenset[str]) -> Statics:
    """`statics_of(model)` made from `statics_of(old)`: only the places in `redo` (those whose kind,
    neighbours or geometry may differ, from `derive_model`) are written again. The old places'
    own facts are made again from the old model and taken out as a set (`_place` is the only
    source of a place's facts), so the cost follows the change, not the map, beyond one copy."""
    base = statics_of(old)
    r = model.robot
    gone: set[Atom] = set()
    gone_fl: dict[Atom, float] = {}
    fresh: set[Atom] = set()
    fresh_fl: dict[Atom, float] = {}
    for p in sorted(redo):
        if p in old.kind:
            _place(old, p, gone, gone_fl)
        if p in model.kind:
            _place(model, p, fresh, fresh_fl)
    fluents = dict(base.fluents)
    for k in gone_fl:
        del fluents[k]
    fluents.update(fresh_fl)
    fluents[("velocity", r)] = model.velocity
    init = (base.init - gone) | fresh if gone or fresh else base.init
    # the old objects are the robot and the old model's kinds, so this is what a rebuild gives
    return _hold(model, Statics(objects={r: "robot", **model.kind}, init=frozenset(init), fluents=fluents))
