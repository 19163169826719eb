"""Behavior planning and action planning (the paper's section 4.1), from data.

`behaviors.json` is the behavior database: each behavior of a task plan expands to actions.
goto_place_through_doorway adds `check_door` for every door inside the doorway, with the sensor
its `sensing` names, else what its material implies (glass -> ultrasonic, wood/steel -> depth);
move_floor_using_elevator uses the wireless elevator actions, or `push_button` when the robot
has a manipulator. Action planning gives each moving action the navigation parameters of the
kind of its goal place (`nav_params.json`, keyed by class name along the class ancestry).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from functools import cache
from importlib import resources
from typing import Any

from schemas.messages import ActionStep, BehaviorPlan, SensorKind
from services.domain.taxonomy import lineage

from .errors import PlannerError
from .model import PlanningModel

__all__ = ["behavior_db", "nav_params", "sensor_for", "expand", "plan_behaviors", "nav_for"]

_SENSOR_BY_MATERIAL = {"glass": SensorKind.ULTRASONIC, "wood": SensorKind.DEPTH, "steel": SensorKind.DEPTH}


@cache
def behavior_db() -> Mapping[str, Any]:
    data = json.loads(resources.files(__package__).joinpath("behaviors.json").read_text(encoding="utf-8"))
    return {k: v for k, v in data.items() if not k.startswith("_")}


@cache
def nav_params() -> Mapping[str, Mapping[str, float]]:
    data = json.loads(resources.files(__package__).joinpath("nav_params.json").read_text(encoding="utf-8"))
    return {k: v for k, v in data.items() if not k.startswith("_")}


def sensor_for(sensing: SensorKind | None, material: str | None) -> SensorKind:
    if sensing:
        return sensing
    return _SENSOR_BY_MATERIAL.get((material or "").lower(), SensorKind.DEPTH)


def nav_for(model: PlanningModel, place: str) -> Mapping[str, float]:
    table = nav_params()
    info = model.places.get(place)
    for cls in info.classes if info else ():
        for c in lineage(cls):
            if c in table:
                return table[c]
    return table["default"]


def expand(model: PlanningModel, behavior: Sequence[str]) -> tuple[ActionStep, ...]:
    """The actions of one behavior, with sensors and navigation parameters."""
    entry = behavior_db().get(behavior[0])
    if entry is None:
        raise PlannerError(f"behavior {behavior[0]} is not in the behavior database")
    params = entry["params"]
    if len(params) != len(behavior) - 1:
        raise PlannerError(f"{behavior[0]} takes {len(params)} arguments, got {len(behavior) - 1}")
    bind = dict(zip(params, behavior[1:], strict=True))
    to = bind.get("to")
    floor = model.places[to].floor if to is not None and to in model.places else None
    bind["floor"] = str(floor) if floor is not None else "unknown"
    out: list[ActionStep] = []
    for a in entry["actions"]:
        name = a.get("manipulator", a["name"]) if model.has_manipulator and "manipulator" in a else a["name"]
        if a.get("per") == "door":
            for door in model.doors.get(bind["dw"], ()):
                out.append(ActionStep(name=name, args=(door.name,), sensor=sensor_for(door.sensing, door.material)))
            continue
        args = tuple(bind[x] for x in a["args"])
        nav = nav_for(model, bind[a["nav"]]) if "nav" in a else None
        out.append(ActionStep(name=name, args=args, max_speed=nav["max_speed"] if nav else None,
                              inflation=nav["inflation"] if nav else None))
    return tuple(out)


def plan_behaviors(model: PlanningModel, behaviors: Sequence[Sequence[str]],
                   durations: Sequence[float], starts: Sequence[float] | None = None) -> tuple[BehaviorPlan, ...]:
    """Behavior plans back to back (or at the given start times) with their actions."""
    out, t = [], 0.0
    for i, (b, d) in enumerate(zip(behaviors, durations, strict=True)):
        s = starts[i] if starts is not None else t
        out.append(BehaviorPlan(behavior=tuple(b), start=round(s, 6), duration=round(d, 6), actions=expand(model, b)))
        t = s + d
    return tuple(out)
