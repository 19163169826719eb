"""Reading PDDL back: a problem written by `writer.write_problem`, and the steps of a temporal plan
an external planner prints (the inverse of the writer, for tests and back-ends)."""

from __future__ import annotations

from ..errors import PddlSyntaxError
from ..sexpr import SExpr, parse_all, parse_sexpr
from .domain import typed_list
from .problem import PddlProblem
from .statics import Atom

__all__ = ["parse_problem", "parse_plan_steps"]


def _flat(a: SExpr) -> Atom:
    if not isinstance(a, list) or not all(isinstance(x, str) for x in a):
        raise PddlSyntaxError(f"expected an atom, found {a!r}")
    return tuple(str(x) for x in a)


def parse_problem(text: str) -> PddlProblem:
    """Read a problem written by `write_problem` (names stay as written: PDDL names)."""
    root = parse_sexpr(text)
    if not isinstance(root, list) or root[:1] != ["define"]:
        raise PddlSyntaxError("a problem starts with (define ...)")
    name, objects, init, fluents, goal = "", {}, set(), {}, []
    for part in root[1:]:
        if not isinstance(part, list) or not part:
            continue
        if part[0] == "problem":
            name = str(part[1])
        elif part[0] == ":objects":
            objects = dict(typed_list(part[1:]))
        elif part[0] == ":init":
            for fact in part[1:]:
                if isinstance(fact, list) and fact[:1] == ["="]:
                    fluents[_flat(fact[1])] = float(str(fact[2]))
                else:
                    init.add(_flat(fact))
        elif part[0] == ":goal":
            g = part[1]
            goal = [_flat(x) for x in g[1:]] if isinstance(g, list) and g[:1] == ["and"] else [_flat(g)]
    return PddlProblem(name=name, objects=objects, init=frozenset(init), fluents=fluents, goal=tuple(goal))


def parse_plan_steps(text: str) -> list[tuple[float, tuple[str, ...], float]]:
    """`t: (action args) [d]` lines of a temporal plan -> (time, (action, *args), duration)."""
    steps = []
    for line in text.splitlines():
        line = line.split(";", 1)[0].strip()
        if not line:
            continue
        t, rest = line.split(":", 1)
        body, _, dur = rest.partition("[")
        (expr,) = parse_all(body)
        assert isinstance(expr, list)
        steps.append((float(t), tuple(str(x) for x in expr), float(dur.rstrip("] ")) if dur else 0.0))
    return steps
