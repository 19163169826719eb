"""Name map, domain and problem writing."""

from __future__ import annotations

import io
from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from schemas.messages import PlanRequest, TaskKind
from services.planner.core import PlannerCore, Prepared
from services.planner.names import RESERVED, NameMap
from services.planner.pddl import load_domain, parse_problem, problem_text, write_problem
from services.planner.sexpr import parse_sexpr
from tests.planner.planner_worlds import mini


@given(st.sets(st.text(min_size=1, max_size=8)))
def test_name_map_is_one_to_one_and_safe(names: set[str]) -> None:
    m = NameMap.build(names)
    assert set(m.to_pddl) == names
    assert len(set(m.to_pddl.values())) == len(names)
    for n, p in m.to_pddl.items():
        assert m.model(p) == n and m.model(p.upper()) == n
        assert p[0].isalpha() and p == p.lower() and p not in RESERVED
        assert all(c.isalnum() or c in "_-" for c in p)


def test_name_map_keeps_safe_names_and_splits_case_collisions() -> None:
    m = NameMap.build(["corridor11", "Corridor11", "and", "robot", "2nd floor", "n_2nd_floor"])
    assert m.pddl("corridor11") == "corridor11"
    assert m.pddl("n_2nd_floor") == "n_2nd_floor"
    others = {m.pddl(x) for x in ("Corridor11", "and", "robot", "2nd floor")}
    assert "corridor11" not in others and "and" not in others and "robot" not in others
    assert len(others) == 4


def test_domain_has_the_papers_actions_and_listing3() -> None:
    d = load_domain()
    assert set(d.actions) == {"goto_place", "goto_place_through_doorway", "move_floor_using_elevator",
                              "get_stuff", "give_stuff", "inspect_place", "check"}
    g = d.actions["goto_place"]
    assert g.params == (("?r", "robot"), ("?from", "leafplace"), ("?to", "leafplace"))
    assert g.duration == ["/", ["distance", "?from", "?to"], ["velocity", "?r"]]
    conds = {(w, tuple(c)) for w, c in g.conditions}
    assert ("all", ("isConnectedTo", "?from", "?to")) in conds
    assert ("start", ("isLocatedAt", "?r", "?from")) in conds
    assert [p for p, _ in d.actions["move_floor_using_elevator"].params] == ["?r", "?from", "?to", "?dw_from",
                                                                             "?dw_to", "?ev"]
    assert d.actions["inspect_place"].fixed_duration() == 60.0
    assert d.actions["move_floor_using_elevator"].fixed_duration() == 60.0


def _prep(req: PlanRequest, **kw: Any) -> Prepared:
    db = mini(**kw)
    core = PlannerCore(ondemand=lambda r, a: db, clock=lambda: 0.0)
    prep = core.prepare(req)
    assert isinstance(prep, Prepared), prep
    return prep


def test_problem_lists_only_usable_places_and_their_connections() -> None:
    prep = _prep(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r22"))
    pb = prep.problem
    # closed hinged door, too narrow doorway, elevator the robot cannot open: not objects at all
    for gone in ("doorway15", "doorway16", "ev2"):
        assert gone not in pb.objects
    assert pb.objects["doorway14"] == "doorway"  # an automatic door does not close its doorway
    assert pb.objects["ev1"] == "elevator" and pb.objects["c11"] == "leafplace"
    used = {a for f in pb.init if f[0] == "isConnectedTo" for a in f[1:]}
    assert used <= set(pb.objects)
    assert ("isConnectedTo", "c11", "c12") in pb.init and ("isConnectedTo", "c12", "c11") in pb.init
    assert pb.fluents[("distance", "c11", "dw_lobby")] == 5.0
    assert pb.goal == (("isLocatedAt", "bot1", "r22"),)


def test_problem_text_round_trips_and_is_deterministic() -> None:
    prep = _prep(PlanRequest(robot="bot1", task=TaskKind.SURVEILLANCE, places=("room14", "r11"), return_home=True))
    text = problem_text(prep.problem, prep.names)
    assert text == problem_text(prep.problem, prep.names)
    buf = io.StringIO()
    write_problem(prep.problem, prep.names, buf)
    assert buf.getvalue() == text
    back = parse_problem(text)
    assert back.init == prep.problem.init and dict(back.fluents) == dict(prep.problem.fluents)
    assert back.goal == prep.problem.goal and dict(back.objects) == dict(prep.problem.objects)
    assert ("inspect_after", "room14", "r11") in back.init
    assert isinstance(parse_sexpr(text), list)
