"""Scenario files: the simulated world's start and the changes to inject, as JSON.

    {
      "seed": 7,                        # RNG seed of the fleet (elevator losses, car waits)
      "start_hour": 10.0,               # hour of the day at simulated time 0 (automatic doors)
      "elevator_loss": 0.05,            # probability that one wireless elevator call is lost
      "robots": {"nrlab04_1": "corridor32"},          # start places (default: isLocatedAt)
      "events": [                                      # tosm.WorldEvent fields
        {"at": 200.0, "kind": "place_blocked", "subject": "road3"},
        {"at": 0, "kind": "door_closed", "subject": "hingeddoor111"},
        {"at": 300, "kind": "elevator_comm_lost", "subject": "elevator2"},
        {"at": 900, "kind": "elevator_comm_restored", "subject": "elevator2"}
      ]
    }

Every key is optional; unknown keys are an error (a misspelt key must not be silently ignored).
`kind` is a `WorldEventKind` value; `at` is in simulated seconds (omit it: from the start).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from schemas.robot import WorldEvent, WorldEventKind

from ..errors import ScenarioError

__all__ = ["SimScenario", "load_scenario", "parse_scenario", "SCENARIO_DIR"]

SCENARIO_DIR = Path(__file__).parent / "scenarios"
_KEYS = {"seed", "start_hour", "elevator_loss", "robots", "events", "_comment", "title"}


@dataclass(frozen=True)
class SimScenario:
    seed: int = 0
    start_hour: float | None = None
    elevator_loss: float = 0.0
    placements: Mapping[str, str] = field(default_factory=dict)
    events: tuple[WorldEvent, ...] = ()
    title: str = ""


def _event(i: int, raw: Any) -> WorldEvent:
    if not isinstance(raw, dict):
        raise ScenarioError(f"events[{i}] must be an object with kind and subject")
    extra = set(raw) - {"at", "kind", "subject", "place", "source"}
    if extra:
        raise ScenarioError(f"events[{i}] has unknown key(s) {', '.join(sorted(extra))}")
    try:
        kind = WorldEventKind(str(raw.get("kind")))
    except ValueError:
        raise ScenarioError(f"events[{i}].kind {raw.get('kind')!r} is not one of "
                            f"{', '.join(k.value for k in WorldEventKind)}") from None
    subject, at = raw.get("subject"), raw.get("at", 0.0)
    if not isinstance(subject, str) or not subject:
        raise ScenarioError(f"events[{i}] needs a subject (a place, door, elevator or robot name)")
    if not isinstance(at, int | float) or isinstance(at, bool) or at < 0:
        raise ScenarioError(f"events[{i}].at must be simulated seconds >= 0, got {at!r}")
    return WorldEvent(kind=kind, subject=subject, at=float(at), place=str(raw.get("place", "")),
                      source=str(raw.get("source", "scenario")))


def parse_scenario(data: Any) -> SimScenario:
    if not isinstance(data, dict):
        raise ScenarioError("a scenario is a JSON object")
    extra = set(data) - _KEYS
    if extra:
        raise ScenarioError(f"unknown scenario key(s) {', '.join(sorted(extra))}; known: {', '.join(sorted(_KEYS))}")
    robots = data.get("robots", {})
    if not isinstance(robots, dict) or not all(isinstance(v, str) for v in robots.values()):
        raise ScenarioError("robots must map robot names to start places")
    loss = data.get("elevator_loss", 0.0)
    if not isinstance(loss, int | float) or not 0.0 <= loss <= 1.0:
        raise ScenarioError(f"elevator_loss must be a probability in [0, 1], got {loss!r}")
    events = data.get("events", [])
    if not isinstance(events, list):
        raise ScenarioError("events must be a list")
    hour = data.get("start_hour")
    return SimScenario(seed=int(data.get("seed", 0)), start_hour=float(hour) if hour is not None else None,
                       elevator_loss=float(loss), placements=dict(robots),
                       events=tuple(_event(i, e) for i, e in enumerate(events)), title=str(data.get("title", "")))


def load_scenario(path: str | Path) -> SimScenario:
    """A scenario file by path, or by name from the bundled `scenarios/` directory."""
    p = Path(path)
    if not p.exists() and (SCENARIO_DIR / f"{path}.json").exists():
        p = SCENARIO_DIR / f"{path}.json"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"no scenario file {path} (bundled: "
                            f"{', '.join(sorted(x.stem for x in SCENARIO_DIR.glob('*.json')))})") from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{p}: not JSON: {exc}") from None
    return parse_scenario(data)
