"""Join plans: rules compiled against the fact index, one plan per (rule, triggering atom).

A plan binds the triggering fact, then visits the other atoms in an order chosen so each lookup
uses a bound subject or object (by_ps / by_po indexes), and tests each built-in as soon as its
arguments are bound. The same machinery checks a head fact for re-derivation (head bound first).
"""

from __future__ import annotations

import dataclasses
import functools
import operator
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from ..terms import Lit, Triple, py_value
from ..vocab import RDF_TYPE
from .errors import RuleCompileError
from .model import Arg, Atom, Builtin, Rule, Var

__all__ = ["Index", "Plan", "Trigger", "Program", "key_of"]

CONST, BOUND, FREE, SAME = 0, 1, 2, 3  # SAME: the object is the same free variable as the subject


def key_of(t: Triple) -> tuple[str, Any]:
    return ("T", t[2]) if t[1] == RDF_TYPE and isinstance(t[2], str) else ("P", t[1])


class Index:
    """The current facts, with per-predicate subject and object indexes for the predicates that some
    lookup needs (most data properties need neither: only membership in `facts`)."""

    __slots__ = ("facts", "ps", "po", "_ps_preds", "_po_preds")

    def __init__(self, ps_preds: frozenset[str], po_preds: frozenset[str]) -> None:
        self.facts: set[Triple] = set()
        self.ps: dict[str, dict[Any, set[Any]]] = {}
        self.po: dict[str, dict[Any, set[Any]]] = {}
        self._ps_preds, self._po_preds = ps_preds, po_preds

    def indexed(self) -> tuple[frozenset[str], frozenset[str]]:
        """The predicates with a subject index and those with an object index."""
        return self._ps_preds, self._po_preds

    def add(self, t: Triple) -> None:
        s, p, o = t
        self.facts.add(t)
        if p in self._ps_preds:
            d = self.ps.get(p)
            if d is None:
                d = self.ps[p] = {}
            vals = d.get(s)
            if vals is None:
                d[s] = {o}
            else:
                vals.add(o)
        if p in self._po_preds:
            d = self.po.get(p)
            if d is None:
                d = self.po[p] = {}
            vals = d.get(o)
            if vals is None:
                d[o] = {s}
            else:
                vals.add(s)

    def add_all(self, ts: Iterable[Triple]) -> None:
        """`add` for many facts (the initial materialisation): the same indexes, fewer lookups."""
        facts, ps_preds, po_preds, ps, po = self.facts, self._ps_preds, self._po_preds, self.ps, self.po
        for t in ts:
            facts.add(t)
            s, p, o = t
            if p in ps_preds:
                ps.setdefault(p, {}).setdefault(s, set()).add(o)
            if p in po_preds:
                po.setdefault(p, {}).setdefault(o, set()).add(s)

    def remove(self, t: Triple) -> None:
        s, p, o = t
        self.facts.discard(t)
        if p in self._ps_preds:
            d = self.ps[p]
            vals = d[s]
            vals.discard(o)
            if not vals:
                del d[s]
        if p in self._po_preds:
            d = self.po[p]
            vals = d[o]
            vals.discard(s)
            if not vals:
                del d[o]


@functools.lru_cache(maxsize=65536)
def _number(t: object) -> float | None:
    if isinstance(t, Lit):
        v = py_value(t)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return float(v)
    return None


def _compare(op: Callable[[float, float], bool]) -> Callable[[object, object], bool]:
    def test(a: object, b: object) -> bool:
        x, y = _number(a), _number(b)
        return x is not None and y is not None and op(x, y)
    return test


def _equal(a: object, b: object) -> bool:
    x, y = _number(a), _number(b)
    return x == y if x is not None and y is not None else a == b


_BUILTIN_FNS: dict[str, Callable[[object, object], bool]] = {
    "lessThan": _compare(operator.lt), "greaterThan": _compare(operator.gt),
    "lessThanOrEqual": _compare(operator.le), "greaterThanOrEqual": _compare(operator.ge),
    "equal": _equal, "notEqual": lambda a, b: not _equal(a, b),
}


@dataclasses.dataclass(frozen=True, slots=True)
class _AtomStep:
    p: str
    s_mode: int
    s: Any  # constant term or variable slot
    o_mode: int
    o: Any


@dataclasses.dataclass(frozen=True, slots=True)
class _TestStep:
    fn: Callable[[object, object], bool]
    args: tuple[tuple[bool, Any], ...]  # (is_slot, slot or constant)


@dataclasses.dataclass(frozen=True)
class Plan:
    nslots: int
    start: tuple[tuple[int, Any], tuple[int, Any]]  # how the trigger fact's s and o bind: (mode, slot/const)
    steps: tuple[_AtomStep | _TestStep, ...]
    out: tuple[tuple[tuple[bool, Any], str, tuple[bool, Any]], ...]  # atoms to instantiate per match

    def bind(self, s: Any, o: Any) -> list[Any] | None:
        env: list[Any] = [None] * self.nslots
        (sm, sv), (om, ov) = self.start
        if sm == CONST:
            if sv != s:
                return None
        else:
            env[sv] = s
        if om == CONST:
            if ov != o:
                return None
        elif om == SAME:
            if s != o:
                return None
        else:
            env[ov] = o
        return env

    def solve(self, index: Index, env: list[Any], limit: int = 0) -> list[tuple[Triple, ...]]:
        """Instantiated `out` atoms of every match (at most `limit` matches if limit > 0)."""
        found: list[tuple[Triple, ...]] = []
        _run(index, self.steps, 0, env, self.out, found, limit)
        return found


def _term(spec: tuple[bool, Any], env: list[Any]) -> Any:
    return env[spec[1]] if spec[0] else spec[1]


def _run(index: Index, steps: tuple[Any, ...], i: int, env: list[Any], out: tuple[Any, ...],
         found: list[tuple[Triple, ...]], limit: int) -> bool:
    if i == len(steps):
        found.append(tuple((_term(s, env), p, _term(o, env)) for s, p, o in out))
        return 0 < limit <= len(found)
    st = steps[i]
    if type(st) is _TestStep:
        a, b = (_term(x, env) for x in st.args)
        return st.fn(a, b) and _run(index, steps, i + 1, env, out, found, limit)
    s = st.s if st.s_mode == CONST else env[st.s] if st.s_mode == BOUND else None
    o = st.o if st.o_mode == CONST else env[st.o] if st.o_mode == BOUND else None
    if s is not None and o is not None:
        return (s, st.p, o) in index.facts and _run(index, steps, i + 1, env, out, found, limit)
    if s is not None:
        for val in tuple(index.ps.get(st.p, {}).get(s, ())):
            env[st.o] = val
            if _run(index, steps, i + 1, env, out, found, limit):
                return True
        env[st.o] = None
        return False
    if o is not None:
        for val in tuple(index.po.get(st.p, {}).get(o, ())):
            env[st.s] = val
            if _run(index, steps, i + 1, env, out, found, limit):
                return True
        env[st.s] = None
        return False
    for subj, objs in tuple(index.ps.get(st.p, {}).items()):
        env[st.s] = subj
        for val in tuple(objs):
            if st.o_mode == SAME:
                if val != subj:
                    continue
            else:
                env[st.o] = val
            if _run(index, steps, i + 1, env, out, found, limit):
                return True
    env[st.s] = None
    if st.o_mode != SAME:
        env[st.o] = None
    return False


#: The expected number of values a lookup yields: (predicate, subject known?) -> average fan-out;
#: a lookup missing from it has no index to use.
Fanout = dict[tuple[str, bool], float]


def compile_plan(start: Atom, atoms: Iterable[Atom], builtins: Iterable[Builtin], out: Iterable[Atom],
                 fanout: Fanout | None = None) -> Plan:
    """`fanout` breaks ties between equally bound atoms by the facts' average fan-out (without it:
    the rule's own order)."""
    slots: dict[Var, int] = {}

    def slot(v: Var) -> int:
        return slots.setdefault(v, len(slots))

    bound: set[Var] = set()

    def mode(a: Arg) -> tuple[int, Any]:
        if not isinstance(a, Var):
            return CONST, a
        return (BOUND if a in bound else FREE), slot(a)

    sm = mode(start.s)
    if isinstance(start.s, Var):
        bound.add(start.s)
    om = (SAME, slot(start.o)) if isinstance(start.o, Var) and start.o == start.s else mode(start.o)
    if isinstance(start.o, Var):
        bound.add(start.o)
    todo_atoms = list(atoms)
    todo_tests = list(builtins)
    steps: list[_AtomStep | _TestStep] = []

    def ready_tests() -> None:
        for b in list(todo_tests):
            if all(not isinstance(a, Var) or a in bound for a in b.args):
                steps.append(_TestStep(_BUILTIN_FNS[b.op], tuple(
                    (True, slot(a)) if isinstance(a, Var) else (False, a) for a in b.args)))
                todo_tests.remove(b)

    def score(a: Atom) -> int:
        s_known = not isinstance(a.s, Var) or a.s in bound
        o_known = not isinstance(a.o, Var) or a.o in bound
        if s_known and o_known:
            return 5
        if s_known:
            return 4
        if isinstance(a.o, Var) and o_known:
            return 3  # a join on the object: usually few subjects
        if o_known:
            return 1 if a.p == RDF_TYPE else 2  # a constant value (true) or a class: many subjects
        return 0

    def cost(a: Atom) -> float:
        if fanout is None:
            return 0.0
        s_known = not isinstance(a.s, Var) or a.s in bound
        o_known = not isinstance(a.o, Var) or a.o in bound
        if s_known and o_known:
            return 0.0
        return fanout.get((a.p, s_known), float("inf"))

    ready_tests()
    while todo_atoms:
        best = max(todo_atoms, key=lambda a: (score(a), -cost(a)))  # first among equals: the rule's order
        todo_atoms.remove(best)
        s_m = mode(best.s)
        if isinstance(best.s, Var):
            bound.add(best.s)
        o_m = (SAME, s_m[1]) if best.o == best.s and s_m[0] == FREE else mode(best.o)
        if isinstance(best.o, Var):
            bound.add(best.o)
        steps.append(_AtomStep(best.p, s_m[0], s_m[1], o_m[0], o_m[1]))
        ready_tests()
    if todo_tests:
        raise RuleCompileError(f"built-in {todo_tests[0].render()} has an argument no atom binds")
    outs = []
    for a in out:
        for x in (a.s, a.o):
            if isinstance(x, Var) and x not in bound:
                raise RuleCompileError(f"{a.render()}: variable {x} is not bound by the body")
        outs.append((_spec(a.s, slot), a.p, _spec(a.o, slot)))
    return Plan(len(slots), (sm, om), tuple(steps), tuple(outs))


def _spec(a: Arg, slot: Callable[[Var], int]) -> tuple[bool, Any]:
    return (True, slot(a)) if isinstance(a, Var) else (False, a)


def _atom_key(a: Atom) -> tuple[str, str]:
    if a.p == RDF_TYPE:
        if isinstance(a.o, Var):
            raise RuleCompileError(f"{a.render()}: a class atom needs a named class")
        return ("T", str(a.o))
    return ("P", a.p)


@dataclasses.dataclass(frozen=True)
class Trigger:
    rule: Rule
    plan: Plan


class Program:
    """Rules indexed by the key of each body atom (forward) and of each head atom (re-derivation)."""

    def __init__(self, rules: Iterable[Rule], constraints: Iterable[Rule],
                 derivation_rules: Iterable[Rule] | None = None) -> None:
        """`derivation_rules` (default: `rules`) explain and re-derive facts: the same rules as
        written, where `rules` may be their leaner forms for forward chaining."""
        self.forward: dict[tuple[str, Any], list[Trigger]] = {}
        self.backward: dict[tuple[str, Any], list[Trigger]] = {}
        self.checks: dict[tuple[str, Any], list[Trigger]] = {}
        rules = list(rules)
        for r in rules:
            for i, a in enumerate(r.body):
                rest = r.body[:i] + r.body[i + 1:]
                self.forward.setdefault(_atom_key(a), []).append(Trigger(r, compile_plan(a, rest, r.builtins, r.head)))
        for r in (rules if derivation_rules is None else derivation_rules):
            for h in r.head:
                self.backward.setdefault(_atom_key(h), []).append(Trigger(r, compile_plan(h, r.body, r.builtins, r.body)))
        for c in constraints:
            for i, a in enumerate(c.body):
                rest = c.body[:i] + c.body[i + 1:]
                self.checks.setdefault(_atom_key(a), []).append(Trigger(c, compile_plan(a, rest, c.builtins, c.body)))

    def replan_backward(self, rules: Iterable[Rule], fanout: Fanout) -> None:
        """Re-derivation plans ordered by the facts' fan-out, once the facts are known: a head
        canWorkingAt(r, lp) is re-derived from lp's few containers, not from the robot's
        thousands of places (Rule 1 on a campus). Only lookups some plan already uses are taken."""
        self.backward = {}
        for r in rules:
            for h in r.head:
                self.backward.setdefault(_atom_key(h), []).append(
                    Trigger(r, compile_plan(h, r.body, r.builtins, r.body, fanout)))

    def lookups(self) -> tuple[set[str], set[str]]:
        """Predicates whose subject index / object index some plan step uses."""
        ps: set[str] = set()
        po: set[str] = set()
        for table in (self.forward, self.backward, self.checks):
            for trigs in table.values():
                for trig in trigs:
                    for st in trig.plan.steps:
                        if type(st) is not _AtomStep:
                            continue
                        s_known, o_known = st.s_mode in (CONST, BOUND), st.o_mode in (CONST, BOUND)
                        if s_known and o_known:
                            continue
                        (po if o_known else ps).add(st.p)
        return ps, po

    @staticmethod
    def fire(triggers: list[Trigger], index: Index, t: Triple, limit: int = 0) -> Iterator[tuple[Rule, tuple[Triple, ...]]]:
        for trig in triggers:
            env = trig.plan.bind(t[0], t[2])
            if env is None:
                continue
            for match in trig.plan.solve(index, env, limit):
                yield trig.rule, match
