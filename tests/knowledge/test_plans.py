"""Join plans: a tie between equally bound atoms goes to the one with the smaller fan-out."""

from __future__ import annotations

from services.knowledge.reasoner.model import Atom, Var
from services.knowledge.reasoner.plans import _AtomStep, compile_plan

WORKS, INSIDE = "urn:t#canWorkingAt", "urn:t#isInsideOf"
R, P, LP = Var("r"), Var("p"), Var("lp")
HEAD = Atom(R, WORKS, LP)
BODY = (Atom(R, WORKS, P), Atom(LP, INSIDE, P))


def _first_lookup(fanout: dict[tuple[str, bool], float] | None) -> str:
    plan = compile_plan(HEAD, BODY, (), BODY, fanout)
    first = plan.steps[0]
    assert isinstance(first, _AtomStep)
    return first.p


def test_without_fanout_the_rules_order_decides() -> None:
    assert _first_lookup(None) == WORKS


def test_the_lookup_with_fewer_values_goes_first() -> None:
    # a robot works at thousands of places; a place is inside one or two
    assert _first_lookup({(WORKS, True): 8500.0, (INSIDE, True): 1.2}) == INSIDE
    assert _first_lookup({(WORKS, True): 1.0, (INSIDE, True): 3.0}) == WORKS


def test_a_lookup_without_an_index_is_not_taken() -> None:
    assert _first_lookup({(WORKS, True): 8500.0}) == WORKS
