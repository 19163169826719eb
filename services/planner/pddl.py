"""PDDL: the domain (`domain.pddl`, read once), the problem of a task, its text and its reader.

`build_problem` makes a `PddlProblem` value in model names; `write_problem` renders it to an
`IO[str]` through a `NameMap` (strings and files are thin wrappers). The problem holds only the
places the robot may use, `isConnectedTo` in both directions between them (which keeps an
external planner's grounding small), `distance` for every listed connection, `canWorkingAt` and
`canGoThrough` for every usable place, and the goal of the task. Output is deterministic.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import IO

from schemas.messages import TaskKind

from .errors import PddlSyntaxError
from .model import PlanningModel
from .names import NameMap
from .sexpr import SExpr, parse_all, parse_sexpr
from .tasks import TaskSpec

__all__ = ["PddlProblem", "Domain", "ActionSchema", "build_problem", "write_problem", "write_problem_head", "pddl_atom", "problem_text",
           "parse_problem", "domain_text", "load_domain", "name_map", "fmt_number"]

Atom = tuple[str, ...]


@dataclass(frozen=True)
class PddlProblem:
    name: str
    objects: Mapping[str, str]  # object -> type
    init: frozenset[Atom]
    fluents: Mapping[Atom, float]  # ("distance", a, b) -> metres
    goal: tuple[Atom, ...]  # a conjunction of atoms
    # isConnectedTo of init as sorted neighbour lists, when the writer has them at hand (else None)
    adjacency: Mapping[str, tuple[str, ...]] | None = field(default=None, compare=False, repr=False)

    def objects_of(self, kind: str) -> list[str]:
        return sorted(o for o, t in self.objects.items() if t == kind)


@dataclass(frozen=True)
class ActionSchema:
    name: str
    params: tuple[tuple[str, str], ...]  # (?var, type)
    duration: SExpr
    conditions: tuple[tuple[str, SExpr], ...]  # ("start" | "all" | "end", formula)
    effect: SExpr

    def fixed_duration(self) -> float | None:
        return float(self.duration) if isinstance(self.duration, str) else None


@dataclass(frozen=True)
class Domain:
    name: str
    parents: Mapping[str, str]  # type -> parent type
    actions: Mapping[str, ActionSchema]

    def subtype(self, t: str, of: str) -> bool:
        for _ in range(32):
            if t == of:
                return True
            if t not in self.parents:
                return False
            t = self.parents[t]
        return False


def fmt_number(v: float) -> str:
    s = f"{float(v):.6f}".rstrip("0").rstrip(".")
    return s if s not in ("", "-0") else "0"


# ----------------------------------------------------------------------------------------- domain


@cache
def domain_text() -> str:
    return resources.files(__package__).joinpath("domain.pddl").read_text(encoding="utf-8")


def _typed_list(items: list[SExpr]) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    pending: list[str] = []
    it = iter(items)
    for tok in it:
        if tok == "-":
            t = next(it)
            if not isinstance(t, str):
                raise PddlSyntaxError("'either' types are not supported")
            out += [(p, t) for p in pending]
            pending = []
        elif isinstance(tok, str):
            pending.append(tok)
        else:
            raise PddlSyntaxError(f"unexpected {tok!r} in a typed list")
    return out + [(p, "object") for p in pending]


def _conditions(expr: SExpr) -> tuple[tuple[str, SExpr], ...]:
    if isinstance(expr, list) and expr and expr[0] == "and":
        return tuple(c for e in expr[1:] for c in _conditions(e))
    if isinstance(expr, list) and len(expr) == 3 and expr[0] in ("at", "over") and isinstance(expr[1], str):
        return ((expr[1].lower(), expr[2]),)
    raise PddlSyntaxError(f"a durative condition must be timed: {expr!r}")


def parse_domain(text: str) -> Domain:
    root = parse_sexpr(text)
    if not isinstance(root, list) or root[:1] != ["define"]:
        raise PddlSyntaxError("a domain starts with (define ...)")
    name, parents, actions = "", {}, {}
    for part in root[1:]:
        if not isinstance(part, list) or not part:
            continue
        head = part[0]
        if head == "domain":
            name = str(part[1])
        elif head == ":types":
            parents = dict(_typed_list(part[1:]))
        elif head == ":durative-action":
            fields = {str(part[i]): part[i + 1] for i in range(2, len(part) - 1, 2)}
            dur = fields[":duration"]
            if not (isinstance(dur, list) and len(dur) == 3 and dur[0] == "="):
                raise PddlSyntaxError(f"{part[1]}: duration must be (= ?duration expr)")
            params = fields[":parameters"]
            assert isinstance(params, list)
            actions[str(part[1])] = ActionSchema(
                name=str(part[1]), params=tuple(_typed_list(params)), duration=dur[2],
                conditions=_conditions(fields[":condition"]), effect=fields[":effect"])
    return Domain(name=name, parents=parents, actions=actions)


@cache
def load_domain() -> Domain:
    return parse_domain(domain_text())


# ---------------------------------------------------------------------------------------- problem


@dataclass(frozen=True)
class _Static:
    objects: dict[str, str]
    init: frozenset[Atom]
    fluents: dict[Atom, float]


_STATIC: dict[int, tuple[PlanningModel, _Static]] = {}


def _place_static(model: PlanningModel, p: str, init: set[Atom], fluents: dict[Atom, float]) -> None:
    r, places = model.robot, model.places
    init.add(("canWorkingAt", r, p))
    init.add(("canGoThrough", r, p))
    located = places[p].x is not None and places[p].y is not None
    for q in model.neighbours[p]:
        init.add(("isConnectedTo", p, q))
        if located and places[q].x is not None and places[q].y is not None:
            fluents[("distance", p, q)] = model.distance(p, q)


def _static(model: PlanningModel) -> _Static:
    """The part of every problem of a model that does not depend on the task (cached per model)."""
    hit = _STATIC.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    r = model.robot
    objects: dict[str, str] = {r: "robot"}
    init: set[Atom] = set()
    fluents: dict[Atom, float] = {("velocity", r): model.velocity}
    for p, kind in model.kind.items():
        objects[p] = kind
        _place_static(model, p, init, fluents)
    return _remember(model, _Static(objects=objects, init=frozenset(init), fluents=fluents))


def derive_static(old: PlanningModel, model: PlanningModel, redo: frozenset[str]) -> None:
    """Cache `_static(model)` made from `_static(old)`: only the places in `redo` (the places whose
    kind, neighbours or geometry may differ, from `derive_model`) are written again."""
    base = _static(old)
    r = model.robot
    objects = {k: v for k, v in base.objects.items() if k not in redo}
    init = {a for a in base.init if not (a[0] in ("canWorkingAt", "canGoThrough") and a[2] in redo
                                         or a[0] == "isConnectedTo" and a[1] in redo)}
    fluents = {k: v for k, v in base.fluents.items() if not (k[0] == "distance" and k[1] in redo)}
    for p in sorted(redo):
        if p in model.kind:
            objects[p] = model.kind[p]
            _place_static(model, p, init, fluents)
    objects = {r: "robot", **{p: objects[p] for p in model.kind}}
    _remember(model, _Static(objects=objects, init=frozenset(init), fluents=fluents))


def _remember(model: PlanningModel, st: _Static) -> _Static:
    if len(_STATIC) >= 16:
        _STATIC.pop(next(iter(_STATIC)))
    _STATIC[id(model)] = (model, st)
    return st


def build_problem(model: PlanningModel, spec: TaskSpec) -> PddlProblem:
    r = model.robot
    st = _static(model)
    objects = st.objects
    if spec.stuff:
        objects = {**objects, spec.stuff: "stuff"}
    init: set[Atom] = {("isLocatedAt", r, spec.start)}
    if spec.stuff and spec.pickup:
        init.add(("isLocatedAt", spec.stuff, spec.pickup))
    elif spec.stuff:
        init.add(("holding", r, spec.stuff))  # carried already
    fluents = st.fluents
    goal: list[Atom]
    if spec.kind is TaskKind.GUIDANCE:
        goal = [("isLocatedAt", r, str(spec.goal))]
    elif spec.kind is TaskKind.DELIVERY:
        goal = [("deliver_complete", r, str(spec.stuff), str(spec.goal))]
    elif spec.kind is TaskKind.SURVEILLANCE:
        goal = [("inspected", r, p) for p in spec.places]
        init |= {("inspect_after", a, b) for a, b in zip(spec.places, spec.places[1:], strict=False)}
    else:
        goal = [("checked", r, p) for p in spec.places]
    if spec.return_home and spec.kind in (TaskKind.SURVEILLANCE, TaskKind.PATROL):
        goal.append(("isLocatedAt", r, spec.home_place))
    return PddlProblem(name=f"{r}-{spec.kind.value}", objects=objects, init=st.init | init,
                       fluents=fluents, goal=tuple(goal), adjacency=model.neighbours)


def name_map(problem: PddlProblem) -> NameMap:
    return NameMap.build(problem.objects)


def pddl_atom(a: Atom, names: NameMap) -> str:
    return "(" + " ".join([a[0], *(names.pddl(x) for x in a[1:])]) + ")"


def write_problem_head(problem: PddlProblem, names: NameMap, out: IO[str], domain: str,
                       init: Iterable[Atom], first: str = "") -> None:
    """`(define (problem ...) (:domain ...) (:objects ...) (:init` with the atoms of `init`, sorted."""
    pname = NameMap.build([problem.name]).pddl(problem.name)
    out.write(f"(define (problem {pname})\n  (:domain {domain})\n  (:objects\n")
    by_type: dict[str, list[str]] = {}
    for o, t in problem.objects.items():
        by_type.setdefault(t, []).append(names.pddl(o))
    for t in sorted(by_type):
        out.write(f"    {' '.join(sorted(by_type[t]))} - {t}\n")
    out.write("  )\n  (:init\n" + first)
    for line in sorted(pddl_atom(a, names) for a in init):
        out.write(f"    {line}\n")


def write_problem(problem: PddlProblem, names: NameMap, out: IO[str], domain: str = "tosm-navigation") -> None:
    write_problem_head(problem, names, out, domain, problem.init)
    for line in sorted(f"(= {pddl_atom(k, names)} {fmt_number(v)})" for k, v in problem.fluents.items()):
        out.write(f"    {line}\n")
    out.write("  )\n  (:goal (and\n")
    for g in problem.goal:
        out.write(f"    {pddl_atom(g, names)}\n")
    out.write("  ))\n  (:metric minimize (total-time))\n)\n")


def problem_text(problem: PddlProblem, names: NameMap | None = None) -> str:
    buf = io.StringIO()
    write_problem(problem, names or name_map(problem), buf)
    return buf.getvalue()


def parse_problem(text: str) -> PddlProblem:
    """Read a problem written by `write_problem` (names stay as written: PDDL names)."""
    root = parse_sexpr(text)
    if not isinstance(root, list) or root[:1] != ["define"]:
        raise PddlSyntaxError("a problem starts with (define ...)")
    name, objects, init, fluents, goal = "", {}, set(), {}, []

    def flat(a: SExpr) -> Atom:
        if not isinstance(a, list) or not all(isinstance(x, str) for x in a):
            raise PddlSyntaxError(f"expected an atom, found {a!r}")
        return tuple(str(x) for x in a)

    for part in root[1:]:
        if not isinstance(part, list) or not part:
            continue
        if part[0] == "problem":
            name = str(part[1])
        elif part[0] == ":objects":
            objects = dict(_typed_list(part[1:]))
        elif part[0] == ":init":
            for fact in part[1:]:
                if isinstance(fact, list) and fact[:1] == ["="]:
                    fluents[flat(fact[1])] = float(str(fact[2]))
                else:
                    init.add(flat(fact))
        elif part[0] == ":goal":
            g = part[1]
            goal = [flat(x) for x in g[1:]] if isinstance(g, list) and g[:1] == ["and"] else [flat(g)]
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
