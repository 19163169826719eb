"""The cost compilation: our temporal problem as classical STRIPS + action costs (Fast Downward).

    task = compile_classical(problem, names, domain)
    task.domain_text, task.problem_text        # PDDL for a classical planner
    behaviors = task.behaviors(plan_text)       # its plan back in our actions and model names

Every durative action becomes an instantaneous one whose cost is its duration in centiseconds
(`SCALE`), so a cheapest sequential plan is a shortest back-to-back schedule. Fast Downward takes
one static integer term as an action cost, defined for every reachable grounding, so movement is
compiled to static route facts, one per grounding the temporal domain allows (and our engine
would use), with the cost defined for exactly those; per-robot accessibility (`canGoThrough`,
`canWorkingAt` of every place on the way, `isConnectedTo`, defined distances) is folded into the
routes, which keeps the grounding small. `get_stuff`/`give_stuff` take the place the temporal
action quantifies over as a third argument, dropped on the way back. Pure: text in, text out.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

from .errors import PlannerError
from .names import NameMap
from .pddl import Domain, PddlProblem, pddl_atom, write_problem_head
from .sexpr import SExpr, parse_all

__all__ = ["ClassicalTask", "compile_classical", "SCALE", "FIXED"]

Atom = tuple[str, ...]
SCALE: Final = 100  # cost units per second of duration
FIXED: Final = ("move_floor_using_elevator", "get_stuff", "give_stuff", "inspect_place", "check")
_KEEP: Final = frozenset({"isLocatedAt", "canWorkingAt", "holding", "deliver_complete", "inspect_after",
                          "inspected", "checked"})
_ARITY: Final = {"get_stuff": 2, "give_stuff": 2}  # our arguments of the actions given an extra place

_DOMAIN: Final = """\
; tosm-navigation compiled to classical STRIPS + action costs (services/planner/classical.py).
; Costs are durations in centiseconds; route facts are the movement groundings the robot may use.
(define (domain tosm-navigation-classical)
  (:requirements :strips :typing :negative-preconditions :universal-preconditions
                 :disjunctive-preconditions :action-costs)
  (:types locatable place - object
          robot stuff - locatable
          leafplace doorway elevator - place)
  (:predicates
    (isLocatedAt ?o - locatable ?p - place)
    (canWorkingAt ?r - robot ?p - place)
    (route ?r - robot ?from ?to - leafplace)
    (door_route ?r - robot ?from ?to - leafplace ?dw - doorway)
    (doors_route ?r - robot ?from ?to - leafplace ?dw1 ?dw2 - doorway)
    (elevator_route ?r - robot ?from ?to - leafplace ?dw_from ?dw_to - doorway ?ev - elevator)
    (holding ?r - robot ?s - stuff)
    (deliver_complete ?r - robot ?s - stuff ?p - place)
    (inspect_after ?p - place ?q - place)
    (inspected ?r - robot ?p - place)
    (checked ?r - robot ?p - place))
  (:functions
    (total-cost) - number
    (move_cost ?from ?to - leafplace) - number
    (door_cost ?from ?to - leafplace ?dw - doorway) - number
    (doors_cost ?from ?to - leafplace ?dw1 ?dw2 - doorway) - number)

  (:action goto_place
    :parameters (?r - robot ?from ?to - leafplace)
    :precondition (and (isLocatedAt ?r ?from) (route ?r ?from ?to))
    :effect (and (not (isLocatedAt ?r ?from)) (isLocatedAt ?r ?to)
                 (increase (total-cost) (move_cost ?from ?to))))

  (:action goto_place_through_doorway
    :parameters (?r - robot ?from ?to - leafplace ?dw - doorway)
    :precondition (and (isLocatedAt ?r ?from) (door_route ?r ?from ?to ?dw))
    :effect (and (not (isLocatedAt ?r ?from)) (isLocatedAt ?r ?to)
                 (increase (total-cost) (door_cost ?from ?to ?dw))))

  (:action goto_place_through_doorways
    :parameters (?r - robot ?from ?to - leafplace ?dw1 ?dw2 - doorway)
    :precondition (and (isLocatedAt ?r ?from) (doors_route ?r ?from ?to ?dw1 ?dw2))
    :effect (and (not (isLocatedAt ?r ?from)) (isLocatedAt ?r ?to)
                 (increase (total-cost) (doors_cost ?from ?to ?dw1 ?dw2))))

  (:action move_floor_using_elevator
    :parameters (?r - robot ?from ?to - leafplace ?dw_from ?dw_to - doorway ?ev - elevator)
    :precondition (and (isLocatedAt ?r ?from) (elevator_route ?r ?from ?to ?dw_from ?dw_to ?ev))
    :effect (and (not (isLocatedAt ?r ?from)) (isLocatedAt ?r ?to)
                 (increase (total-cost) {move_floor_using_elevator})))

  (:action get_stuff
    :parameters (?r - robot ?s - stuff ?p - leafplace)
    :precondition (and (isLocatedAt ?r ?p) (isLocatedAt ?s ?p))
    :effect (and (holding ?r ?s) (increase (total-cost) {get_stuff})))

  (:action give_stuff
    :parameters (?r - robot ?s - stuff ?p - leafplace)
    :precondition (and (holding ?r ?s) (isLocatedAt ?r ?p))
    :effect (and (not (holding ?r ?s)) (isLocatedAt ?s ?p) (deliver_complete ?r ?s ?p)
                 (increase (total-cost) {give_stuff})))

  (:action inspect_place
    :parameters (?r - robot ?p - leafplace)
    :precondition (and (isLocatedAt ?r ?p) (canWorkingAt ?r ?p)
                       (forall (?q - leafplace) (imply (inspect_after ?q ?p) (inspected ?r ?q))))
    :effect (and (inspected ?r ?p) (increase (total-cost) {inspect_place})))

  (:action check
    :parameters (?r - robot ?p - leafplace)
    :precondition (and (isLocatedAt ?r ?p) (canWorkingAt ?r ?p))
    :effect (and (checked ?r ?p) (increase (total-cost) {check})))
)
"""


def _cost(seconds: float) -> int:
    c = round(seconds * SCALE)
    if c < 0:
        raise PlannerError(f"a negative duration ({seconds} s) has no action cost")
    return c


def _eval(e: SExpr, b: Mapping[str, str], fluents: Mapping[Atom, float]) -> float | None:
    """A duration expression under a binding; None if a fluent it needs is undefined."""
    if isinstance(e, str):
        return float(e)
    if e[0] in ("+", "-", "*", "/") and len(e) == 3:
        x, y = _eval(e[1], b, fluents), _eval(e[2], b, fluents)
        if x is None or y is None or (e[0] == "/" and y == 0):
            return None
        return x + y if e[0] == "+" else x - y if e[0] == "-" else x * y if e[0] == "*" else x / y
    key = (str(e[0]), *(b[str(a)] if str(a).startswith("?") else str(a) for a in e[1:]))
    return fluents.get(key)


@dataclass(frozen=True)
class ClassicalTask:
    domain_text: str
    problem_text: str
    durations: Mapping[tuple[str, ...], float]  # walking behavior (model names) -> seconds
    fixed: Mapping[str, float]  # action -> seconds
    names: NameMap

    def behaviors(self, plan_text: str) -> tuple[tuple[str, ...], ...]:
        """A classical plan (`(action args)` lines, `;` comments) as our behaviors, in order."""
        out = []
        for expr in parse_all(plan_text):
            if not isinstance(expr, list) or not expr or not all(isinstance(x, str) for x in expr):
                raise PlannerError(f"not a plan step: {expr!r}")
            name, args = str(expr[0]).lower(), [self.names.model(str(a)) for a in expr[1:]]
            out.append((name, *args[:_ARITY.get(name, len(args))]))
        return tuple(out)

    def duration(self, behavior: tuple[str, ...]) -> float:
        return self.fixed[behavior[0]] if behavior[0] in self.fixed else self.durations[behavior]


def compile_classical(problem: PddlProblem, names: NameMap, domain: Domain) -> ClassicalTask:
    """The classical domain and problem of `problem`; PlannerError if the domain does not compile."""
    fixed: dict[str, float] = {}
    for a in FIXED:
        d = domain.actions[a].fixed_duration() if a in domain.actions else None
        if d is None:
            raise PlannerError(f"the cost compilation needs a fixed duration for {a} in domain.pddl")
        fixed[a] = d
    dom = _DOMAIN.format(**{a: _cost(d) for a, d in fixed.items()})
    init, durations, costs = _routes(problem, domain)
    init |= {a for a in problem.init if a[0] in _KEEP}

    def atom(a: Atom) -> str:
        return pddl_atom(a, names)

    out = io.StringIO()
    write_problem_head(problem, names, out, "tosm-navigation-classical", init, first="    (= (total-cost) 0)\n")
    for line in sorted(f"(= {atom(k)} {v})" for k, v in costs.items()):
        out.write(f"    {line}\n")
    out.write("  )\n  (:goal (and\n")
    for g in problem.goal:
        out.write(f"    {atom(g)}\n")
    out.write("  ))\n  (:metric minimize (total-cost))\n)\n")
    return ClassicalTask(domain_text=dom, problem_text=out.getvalue(), durations=durations, fixed=fixed,
                         names=names)


def _routes(problem: PddlProblem, domain: Domain
            ) -> tuple[set[Atom], dict[tuple[str, ...], float], dict[Atom, int]]:
    """Route facts, the durations of their behaviors and their cost terms.

    A route is a grounding whose temporal conditions other than `isLocatedAt` hold statically and
    whose duration is defined; like the engine (graph.py), no route returns to its start and an
    elevator ride leaves by another doorway."""
    kind, facts, fl = problem.objects, problem.init, problem.fluents
    nbrs: dict[str, list[str]] = {}
    for f in facts:
        if f[0] == "isConnectedTo":
            nbrs.setdefault(f[1], []).append(f[2])
    for lst in nbrs.values():
        lst.sort()
    init: set[Atom] = set()
    durations: dict[tuple[str, ...], float] = {}
    costs: dict[Atom, int] = {}
    for r in problem.objects_of("robot"):
        def ok(*places: str, r: str = r) -> bool:
            return all(("canGoThrough", r, p) in facts and ("canWorkingAt", r, p) in facts for p in places)

        def dur(action: str, *args: str, r: str = r) -> float | None:
            s = domain.actions[action]
            return _eval(s.duration, dict(zip((v for v, _ in s.params), (r, *args), strict=True)), fl)

        for a in problem.objects_of("leafplace"):
            if not ok(a):
                continue
            for b in nbrs.get(a, ()):
                if kind.get(b) == "leafplace" and b != a and ok(b):
                    d = dur("goto_place", a, b)
                    if d is not None:
                        init.add(("route", r, a, b))
                        durations[("goto_place", r, a, b)] = d
                        costs[("move_cost", a, b)] = _cost(d)
                if kind.get(b) != "doorway" or not ok(b):
                    continue
                for c in nbrs.get(b, ()):
                    if c != a and kind.get(c) == "leafplace" and ok(c):
                        d = dur("goto_place_through_doorway", a, c, b)
                        if d is not None:
                            init.add(("door_route", r, a, c, b))
                            durations[("goto_place_through_doorway", r, a, c, b)] = d
                            costs[("door_cost", a, c, b)] = _cost(d)
                    elif kind.get(c) == "doorway" and c != b and ok(c):
                        for t in nbrs.get(c, ()):
                            if t != a and kind.get(t) == "leafplace" and ok(t):
                                d = dur("goto_place_through_doorways", a, t, b, c)
                                if d is not None:
                                    init.add(("doors_route", r, a, t, b, c))
                                    durations[("goto_place_through_doorways", r, a, t, b, c)] = d
                                    costs[("doors_cost", a, t, b, c)] = _cost(d)
                    elif kind.get(c) == "elevator" and ok(c):
                        for dwb in nbrs.get(c, ()):
                            if dwb == b or kind.get(dwb) != "doorway" or not ok(dwb):
                                continue
                            for t in nbrs.get(dwb, ()):
                                if t != a and kind.get(t) == "leafplace" and ok(t):
                                    init.add(("elevator_route", r, a, t, b, dwb, c))
    return init, durations, costs
