"""One sample of every message type (the golden corpus) and hypothesis strategies for any of them.

Re-record the golden files after an intended wire change: `python -m tests.contract.samples`.
"""

from __future__ import annotations

import dataclasses
import enum
import sys
import types
import typing
from pathlib import Path
from typing import Any, get_type_hints

from hypothesis import strategies as st

from schemas import (
    ActionStep,
    BehaviorPlan,
    BehaviorSequence,
    ChangeKind,
    DoorState,
    ErrorCode,
    ErrorReply,
    KnowledgeRevision,
    MapChange,
    MapChanged,
    MapUpdate,
    ObjectInfo,
    OnDemandDatabase,
    OnDemandDelta,
    OnDemandRequest,
    PlaceInfo,
    PlanReply,
    PlanRequest,
    PlanStatus,
    QueryTap,
    ReplyTap,
    SensorKind,
    ServiceInfo,
    TaskKind,
    UpdateAck,
    encode,
)
from schemas.replica import ReplicaStatus, SnapshotPage, SnapshotRequest

GOLDEN = Path(__file__).parent / "golden"

_change = MapChange(kind=ChangeKind.OBJECT_ADDED, subject="chair9", object_class="Chair", place="room311",
                    x=1.5, y=-2.25, z=8.0)
SAMPLES: list[Any] = [
    ErrorReply(code=ErrorCode.UNKNOWN_ROBOT, message="unknown robot 'r2d2'", key="tosm/planner/plan"),
    PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, goal="corridor32", stuff="stuff1", start="corridor11",
                waits=(("elevator1", 42.5), ("doorway115", 0.0))),
    PlanReply(status=PlanStatus.SOLVED_OPTIMAL, robot="kirobot1", task=TaskKind.GUIDANCE,
              behaviors=(("goto_place", "kirobot1", "corridor32", "corridor31"),), duration=12.5,
              timings_ms={"query": 0.4, "planning": 1.1}, revision=3,
              plan=(BehaviorPlan(behavior=("goto_place", "kirobot1", "corridor32", "corridor31"), start=0.0,
                                 duration=12.5, actions=(ActionStep(name="navigate", args=("corridor31",),
                                                                    max_speed=0.5, inflation=0.3),)),),
              pddl_valid=True, wait=4.0),
    BehaviorSequence(robot="kirobot1", revision=2, status=PlanStatus.SOLVED_OPTIMAL,
                     behaviors=(("goto_place", "kirobot1", "a", "b"),), duration=3.0, task=TaskKind.GUIDANCE),
    OnDemandRequest(robot="kirobot1", assigned_at=10.0, since=3),
    OnDemandDatabase(robot="kirobot1", robot_classes=("DifferentialRobot",), revision=1, velocity=0.5,
                     footprint=0.6, located_at="corridor11", can_working_at_asserted=("building1",),
                     can_working_at=("corridor11", "doorway114"), can_not_go_through=("elevator1",),
                     places=(PlaceInfo(name="corridor11", classes=("Corridor",), is_leaf=True, inside=("floor1",),
                                       x=1.0, y=2.0, z=0.0, floor=1, boundary=((0.0, 0.0), (2.0, 0.0), (2.0, 4.0))),),
                     objects=(ObjectInfo(name="automaticdoor114", classes=("AutomaticDoor",), inside="doorway114",
                                         material="glass", sensing=SensorKind.ULTRASONIC, state=DoorState.CLOSED),),
                     connections=(("corridor11", "corridor13"),), relationships=42),
    OnDemandDelta(robot="kirobot1", base_revision=1, revision=2,
                  head=OnDemandDatabase(robot="kirobot1", robot_classes=("DifferentialRobot",), revision=2,
                                        velocity=0.5, located_at="corridor13", relationships=41),
                  places=(PlaceInfo(name="corridor11", classes=("Corridor",), is_leaf=True, blocked=True),),
                  removed_objects=("automaticdoor114",), connections_removed=(("corridor11", "corridor13"),)),
    MapUpdate(changes=(_change,), source="perception", request_id="u1"),
    UpdateAck(revision=4, applied=1, inferred_added=2, request_id="u1"),
    MapChanged(revision=4, changes=(_change,), source="perception"),
    KnowledgeRevision(revision=4, epoch="5f0c9a1e"),
    QueryTap(qid="host-1-1", key="tosm/knowledge/sparql", payload=b"ASK {}", encoding="text/plain",
             service="knowledge"),
    ReplyTap(qid="host-1-1", key="tosm/knowledge/sparql", ok=True, payload=b'{"boolean":true}',
             encoding="application/sparql-results+json", service="knowledge"),
    ServiceInfo(service="knowledge", instance="host-1", site="paper", version="0.1.0", revision=0),
    ReplicaStatus(instance="host-2", primary="tosm/knowledge/update", revision=7, applied=3, catch_ups=1,
                  last_catch_up="missed delta: held revision 3, the next delta seen is 5", forwarded=2, served=40),
    SnapshotRequest(cursor="5f2c0d9e", page=1),
    SnapshotPage(cursor="5f2c0d9e", revision=7, site="paper", page=1, pages=3, graph="urn:tosmnav:graph:asserted",
                 ntriples=b"<https://w3id.org/tosmnav/tosm#room311> <https://w3id.org/tosmnav/tosm#isConnectedTo> "
                          b"<https://w3id.org/tosmnav/tosm#corridor31> .\n"),
]

_NONE = type(None)
_names = st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789_", min_size=1, max_size=12)
_floats = st.floats(allow_nan=False, allow_infinity=False, width=64)


def _strategy(tp: Any) -> st.SearchStrategy[Any]:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return st.one_of(*[st.none() if a is _NONE else _strategy(a) for a in args])
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return st.lists(_strategy(args[0]), max_size=3).map(tuple)
        return st.tuples(*[_strategy(a) for a in args])
    if origin is dict:
        return st.dictionaries(_names, _strategy(args[1]), max_size=3)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return st.sampled_from(list(tp))
    if dataclasses.is_dataclass(tp):
        return strategy_for(tp)
    return {bool: st.booleans(), int: st.integers(-(2**62), 2**62), float: _floats, str: st.text(max_size=20),
            bytes: st.binary(max_size=20)}[tp]


def strategy_for(cls: Any) -> st.SearchStrategy[Any]:
    hints = get_type_hints(cls)
    return st.builds(cls, **{f.name: _strategy(hints[f.name]) for f in dataclasses.fields(cls)})


def write_golden() -> None:
    GOLDEN.mkdir(exist_ok=True)
    for msg in SAMPLES:
        (GOLDEN / f"{type(msg).TYPE}.msgpack").write_bytes(encode(msg))


from tests.contract.samples_robot import ROBOT_SAMPLES; SAMPLES += ROBOT_SAMPLES  # noqa: E402,E702,I001
from tests.contract.samples_sensors import SENSOR_SAMPLES; SAMPLES += SENSOR_SAMPLES  # noqa: E402,E702,I001
from tests.contract.samples_fleet import FLEET_SAMPLES; SAMPLES += FLEET_SAMPLES  # noqa: E402,E702,I001

if __name__ == "__main__":
    write_golden()
    sys.stdout.write(f"wrote {len(SAMPLES)} golden files to {GOLDEN}\n")
