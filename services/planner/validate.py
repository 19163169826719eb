"""Check a plan against the PDDL semantics of the generated problem, in pure Python.

Each step instantiates its action schema from `domain.pddl` with the step's arguments (arity and
types checked), evaluates the duration from the problem's numeric fluents, and runs as two
happenings: at its start the `at start` conditions are checked and the `at start` effects applied,
at its end the `at end` conditions and effects; after every happening the `over all` conditions
of every running action must hold. Effects of a happening are computed in the state before it
(deletes first, then adds), conditional effects included. At equal times ends come before starts.
A plan given without times runs its steps back to back. Finally the goal must hold.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass

from .pddl import ActionSchema, Domain, PddlProblem, load_domain, typed_list
from .pddl.problem import Layered
from .sexpr import SExpr

__all__ = ["ValidationReport", "validate_plan", "PlanInvalid"]

Atom = tuple[str, ...]


@dataclass(frozen=True)
class ValidationReport:
    valid: bool
    reason: str = ""
    duration: float = 0.0  # makespan
    failed_step: int | None = None
    durations: tuple[float, ...] = ()


class PlanInvalid(Exception):
    """Internal: carries the failing step out of the simulation (never leaves this module)."""

    def __init__(self, step: int | None, reason: str) -> None:
        super().__init__(reason)
        self.step, self.reason = step, reason


class _State:
    """The initial facts (shared with the problem, not copied) with the plan's changes on top."""

    __slots__ = ("base", "added", "deleted")

    def __init__(self, base: AbstractSet[Atom]) -> None:
        self.base = base
        self.added: set[Atom] = set()
        self.deleted: set[Atom] = set()

    def __contains__(self, a: object) -> bool:
        return a in self.added or (a in self.base and a not in self.deleted)

    def apply(self, dels: set[Atom], adds: set[Atom]) -> None:
        """Deletes first, then adds (as `state - dels | adds`)."""
        for a in dels:
            self.added.discard(a)
            if a in self.base:
                self.deleted.add(a)
        for a in adds:
            self.deleted.discard(a)
            if a not in self.base:
                self.added.add(a)


class _Index:
    """A problem's initial facts by predicate and by (predicate, place, value), each built when
    first asked for."""

    def __init__(self, init: AbstractSet[Atom]) -> None:
        self.init = init
        self._by_pred: dict[str, list[Atom]] = {}
        self._by_arg: dict[tuple[str, int], dict[str, list[Atom]]] = {}

    def of(self, pred: str) -> list[Atom]:
        hit = self._by_pred.get(pred)
        if hit is None:
            hit = self._by_pred[pred] = [a for a in self.init if a[0] == pred]
        return hit

    def with_value(self, pred: str, k: int, val: str) -> list[Atom]:
        table = self._by_arg.get((pred, k))
        if table is None:
            table = self._by_arg[(pred, k)] = {}
            for a in self.of(pred):
                if k < len(a):
                    table.setdefault(a[k], []).append(a)
        return table.get(val, [])


_INDEXES: dict[int, _Index] = {}  # by id of a problem's init (kept with it, so the id is not reused)


def _index_of(init: AbstractSet[Atom]) -> _Index:
    hit = _INDEXES.get(id(init))
    if hit is None or hit.init is not init:
        if len(_INDEXES) >= 32:
            _INDEXES.pop(next(iter(_INDEXES)))
        hit = _INDEXES[id(init)] = _Index(init)
    return hit


class _World:
    def __init__(self, domain: Domain, problem: PddlProblem, state: _State | None = None) -> None:
        self.domain, self.problem = domain, problem
        self._of_type: dict[str, list[str]] | None = None
        # the simulated state: a quantifier guarded by an atom of its variable visits the objects
        # in that atom's facts (the initial ones indexed once per problem, the plan's changes on
        # top), not every object of the type, so validation follows the plan, not the map
        self.state = state

    def _facts(self, pred: str, want: list[tuple[int, str]]) -> list[Atom]:
        """The facts of `pred` now with the value at the first of the `want` places (all if none)."""
        st = self.state
        assert st is not None
        shared, own = (st.base.shared, st.base.own) if isinstance(st.base, Layered) else (st.base, frozenset())
        cands: list[Atom] = []
        if not isinstance(st.base, Layered) or st.base.shared_predicates is None or pred in st.base.shared_predicates:
            base = _index_of(shared)  # a model's statics: indexed once for all of its problems
            cands = base.with_value(pred, *want[0]) if want else base.of(pred)
        out = [a for a in cands if a not in st.deleted] if st.deleted else list(cands)
        out += [a for a in own if a[0] == pred and a not in st.deleted]
        out += [a for a in st.added if a[0] == pred]
        return out

    @property
    def of_type(self) -> dict[str, list[str]]:
        """The objects of each type (super types included), sorted; made when a quantifier needs it."""
        if self._of_type is None:
            domain = self.domain
            of_type: dict[str, list[str]] = {}
            supers: dict[str, list[str]] = {}  # each object type's super types, computed once per type
            for obj, t in sorted(self.problem.objects.items()):
                cands = supers.get(t)
                if cands is None:
                    cands = supers[t] = sorted(c for c in {*domain.parents, *domain.parents.values(), t, "object"}
                                               if domain.subtype(t, c))
                for cand in cands:
                    of_type.setdefault(cand, []).append(obj)
            self._of_type = of_type
        return self._of_type

    def term(self, x: SExpr, b: Mapping[str, str]) -> str:
        if not isinstance(x, str):
            raise PlanInvalid(None, f"unsupported term {x!r}")
        return b[x] if x.startswith("?") else x

    def holds(self, f: SExpr, b: Mapping[str, str], state: AbstractSet[Atom] | _State) -> bool:
        if not isinstance(f, list) or not f:
            raise PlanInvalid(None, f"unsupported formula {f!r}")
        head = f[0].lower() if isinstance(f[0], str) else ""
        if head == "and":
            return all(self.holds(g, b, state) for g in f[1:])
        if head == "or":
            return any(self.holds(g, b, state) for g in f[1:])
        if head == "not":
            return not self.holds(f[1], b, state)
        if head == "imply":
            return not self.holds(f[1], b, state) or self.holds(f[2], b, state)
        if head in ("exists", "forall"):
            test = any if head == "exists" else all
            guard = f[2] if head == "exists" else _antecedent(f[2])
            pool = self.guarded(f[1], guard, b, state)
            return test(self.holds(f[2], {**b, **nb}, state) for nb in (self.bindings(f[1]) if pool is None else pool))
        if head == "=":
            return self.term(f[1], b) == self.term(f[2], b)
        return (str(f[0]), *(self.term(x, b) for x in f[1:])) in state

    def guarded(self, typed: SExpr, guard: SExpr | None, b: Mapping[str, str],
                state: AbstractSet[Atom] | _State) -> list[dict[str, str]] | None:
        """The bindings of a one-variable quantifier that can make `guard` (a formula that must hold
        for the body to matter) true: the objects at the variable's place in the facts of one of
        its positive atoms, of the variable's type. None: no such atom (every object is tried)."""
        if state is not self.state or guard is None or not isinstance(typed, list):
            return None
        vars_ = typed_list(typed)
        if len(vars_) != 1:
            return None
        var, typ = vars_[0]
        atom = next((a for a in _conjuncts(guard) if var in a[1:]), None)
        if atom is None:
            return None
        pos = atom.index(var)
        want = [(k, self.term(x, b)) for k, x in enumerate(atom) if k and x != var and (not x.startswith("?") or x in b)]
        found = {fact[pos] for fact in self._facts(atom[0], want)
                 if len(fact) == len(atom) and all(fact[k] == val for k, val in want)}
        objects, subtype = self.problem.objects, self.domain.subtype
        return [{var: x} for x in sorted(found) if x in objects and subtype(objects[x], typ)]

    def bindings(self, typed: SExpr) -> list[dict[str, str]]:
        assert isinstance(typed, list)
        vars_ = typed_list(typed)
        pools = [self.of_type.get(t, []) for _, t in vars_]
        return [dict(zip([v for v, _ in vars_], combo, strict=True)) for combo in itertools.product(*pools)]

    def value(self, e: SExpr, b: Mapping[str, str]) -> float:
        if isinstance(e, str):
            try:
                return float(e)
            except ValueError:
                raise PlanInvalid(None, f"unsupported number {e!r}") from None
        op = e[0]
        if op in ("+", "*") or (op == "-" and len(e) == 3) or op == "/":
            vals = [self.value(x, b) for x in e[1:]]
            if op == "+":
                return sum(vals)
            if op == "*":
                out = 1.0
                for v in vals:
                    out *= v
                return out
            if op == "-":
                return vals[0] - vals[1]
            if vals[1] == 0:
                raise PlanInvalid(None, "division by zero in a duration")
            return vals[0] / vals[1]
        if op == "-":
            return -self.value(e[1], b)
        key = (str(op), *(self.term(x, b) for x in e[1:]))
        if key not in self.problem.fluents:
            raise PlanInvalid(None, f"({' '.join(key)}) is undefined")
        return self.problem.fluents[key]

    def effects(self, e: SExpr, b: Mapping[str, str], when: str, state: set[Atom] | _State,
                timed: str | None, adds: set[Atom], dels: set[Atom]) -> None:
        assert isinstance(e, list) and e
        head = e[0].lower() if isinstance(e[0], str) else ""
        if head == "and":
            for g in e[1:]:
                self.effects(g, b, when, state, timed, adds, dels)
        elif head == "at" and len(e) == 3:
            if str(e[1]).lower() == when:
                self.effects(e[2], b, when, state, when, adds, dels)
        elif head == "forall":
            body = e[2]
            cond = body[1] if isinstance(body, list) and body[:1] == ["when"] else None
            if isinstance(cond, list) and cond[:1] == ["at"] and len(cond) == 3:
                cond = cond[2]
            pool = self.guarded(e[1], cond, b, state)
            for nb in self.bindings(e[1]) if pool is None else pool:
                self.effects(body, {**b, **nb}, when, state, timed, adds, dels)
        elif head == "when":
            cond = e[1]
            if isinstance(cond, list) and cond[:1] == ["at"]:
                if str(cond[1]).lower() != when:
                    return
                cond = cond[2]
            if self.holds(cond, b, state):
                self.effects(e[2], b, when, state, timed, adds, dels)
        elif timed == when:
            if head == "not":
                dels.add((str(e[1][0]), *(self.term(x, b) for x in e[1][1:])))
            else:
                adds.add((str(e[0]), *(self.term(x, b) for x in e[1:])))


def _conjuncts(f: SExpr) -> list[list[str]]:
    """The positive atoms every model of `f` makes true (`f` itself, or the atoms of an `and`)."""
    if not isinstance(f, list) or not f or not isinstance(f[0], str):
        return []
    head = f[0].lower()
    if head == "and":
        return [a for g in f[1:] for a in _conjuncts(g)]
    if head in ("or", "not", "imply", "exists", "forall", "=", "at", "when"):
        return []
    return [f] if all(isinstance(x, str) for x in f) else []  # type: ignore[list-item]


def _antecedent(f: SExpr) -> SExpr | None:
    """For `forall x (imply A B)`: A (an object that falsifies A satisfies the body)."""
    if isinstance(f, list) and len(f) == 3 and isinstance(f[0], str) and f[0].lower() == "imply":
        return f[1]
    return None


def _bind(world: _World, schema: ActionSchema, args: Sequence[str]) -> dict[str, str]:
    if len(args) != len(schema.params):
        raise PlanInvalid(None, f"{schema.name} takes {len(schema.params)} arguments, got {len(args)}")
    out = {}
    for (var, t), a in zip(schema.params, args, strict=True):
        if a not in world.problem.objects:
            raise PlanInvalid(None, f"{a} is not an object of the problem")
        if not world.domain.subtype(world.problem.objects[a], t):
            raise PlanInvalid(None, f"{a} is a {world.problem.objects[a]}, not a {t}")
        out[var] = a
    return out


def validate_plan(problem: PddlProblem, behaviors: Sequence[Sequence[str]], *,
                  times: Sequence[float] | None = None, durations: Sequence[float] | None = None,
                  domain: Domain | None = None, tolerance: float = 1e-6) -> ValidationReport:
    """Simulate `behaviors` ((action, *args) each) from the problem's init; check the goal."""
    domain = domain or load_domain()
    state = _State(problem.init)
    world = _World(domain, problem, state)
    step_durs: list[float] = []
    try:
        binds = []
        for i, beh in enumerate(behaviors):
            schema = domain.actions.get(beh[0]) if beh else None
            if schema is None:
                raise PlanInvalid(i, f"unknown action {beh[0] if beh else '(empty)'}")
            try:
                b = _bind(world, schema, beh[1:])
                d = world.value(schema.duration, b)
            except PlanInvalid as e:
                raise PlanInvalid(i, e.reason) from None
            if durations is not None and abs(durations[i] - d) > tolerance:
                raise PlanInvalid(i, f"duration {durations[i]} but the domain gives {d}")
            binds.append((schema, b))
            step_durs.append(d)
        starts: list[float] = []
        t = 0.0
        for i, d in enumerate(step_durs):
            starts.append(times[i] if times is not None else t)
            t = starts[-1] + d
        events = sorted([(starts[i] + step_durs[i], 0, i) for i in range(len(binds))]
                        + [(starts[i], 1, i) for i in range(len(binds))])
        running: set[int] = set()
        for _, is_start, i in events:
            schema, b = binds[i]
            when = "start" if is_start else "end"
            if is_start:
                running.add(i)
            else:
                running.discard(i)
            for w, cond in schema.conditions:
                if w == when and not world.holds(cond, b, state):
                    raise PlanInvalid(i, f"at {when} of {_show(behaviors[i])}: {_show(cond)} does not hold")
            adds: set[Atom] = set()
            dels: set[Atom] = set()
            world.effects(schema.effect, b, when, state, None, adds, dels)
            state.apply(dels, adds)
            for j in sorted(running):
                sj, bj = binds[j]
                for w, cond in sj.conditions:
                    if w == "all" and not world.holds(cond, bj, state):
                        raise PlanInvalid(j, f"over all of {_show(behaviors[j])}: {_show(cond)} does not hold")
        missing = [g for g in problem.goal if g not in state]
        if missing:
            raise PlanInvalid(None, "goal not reached: " + ", ".join(_show(list(g)) for g in missing))
    except PlanInvalid as e:
        return ValidationReport(valid=False, reason=e.reason, failed_step=e.step, durations=tuple(step_durs))
    makespan = max((s + d for s, d in zip(starts, step_durs, strict=True)), default=0.0)
    return ValidationReport(valid=True, duration=makespan, durations=tuple(step_durs))


def _show(x: SExpr | Sequence[str]) -> str:
    if isinstance(x, str):
        return x
    return "(" + " ".join(_show(y) for y in x) + ")"
