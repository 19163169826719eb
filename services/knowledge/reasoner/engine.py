"""The incremental reasoner: asserted facts in, the entailed individual facts kept up to date.

Materialisation is forward chaining over one-step T-box templates and compiled rules (SWRL,
transitivity, class definitions). Updates use DRed: over-delete what has a derivation through a
removed fact, re-derive what still has another one, then insert forward. Facts that follow from
the asserted facts by single-premise T-box steps alone are counted (`_support`) and never
over-deleted, which keeps a change local (a robot's types do not vanish and come back because
one of its canNotGoThrough facts went). Disjointness constraints are checked on every new fact;
an update that violates one is rolled back, so the state is unchanged.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import hashlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from schemas.collector import COLLECTOR_PAUSE

from ..terms import Lit, Term, Triple
from ..vocab import RDF_TYPE, local
from .compile import Constraint, Key, O, S, Step, axiom_rules, compile_templates, constraints
from .errors import InconsistentOntologyError, NotAssertedError, ReasonerError, SchemaChangeError
from .model import Conflict, Delta, Rule, Var
from .plans import Index, Program, key_of
from .schema import Schema, is_schema_triple, read_schema
from .swrl import read_rules

__all__ = ["Reasoner", "ENGINE_MARK"]


def _engine_mark() -> str:
    """A digest of the engine's code: a closure stored under another mark is reasoned again."""
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for f in sorted([*here.glob("*.py"), here.parent / "literals.py", here.parent / "terms.py"]):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:32]


ENGINE_MARK = _engine_mark()


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """No cyclic garbage collection while a bulk of acyclic tuples and sets is built (a fifth of the
    materialisation's time went to collections that find nothing); the previous state is restored."""
    with COLLECTOR_PAUSE:  # shared with every other pause in the process (schemas/collector.py)
        yield


class Reasoner:
    def __init__(self, triples: Iterable[Triple], *, closure: Iterable[Triple] | None = None) -> None:
        """`closure`: the inferred facts of these triples as this engine computed them before (a
        store's inferred graph written under the same `ENGINE_MARK`), taken as they are instead of
        materialising again; the caller vouches for them."""
        with _gc_paused():
            self._build(triples, closure)

    def _build(self, triples: Iterable[Triple], closure: Iterable[Triple] | None = None) -> None:
        schema, tbox, abox = read_schema(triples)
        self.schema: Schema = schema
        self._tbox = frozenset(tbox)
        self._templates = compile_templates(schema)
        self.rules: tuple[Rule, ...] = tuple(read_rules(tbox))
        self.axiom_rules: tuple[Rule, ...] = tuple(axiom_rules(schema))
        self._constraints: dict[str, Constraint] = {c.rule.label: c for c in constraints(schema)}
        self._steps = _compact(self._templates.step)
        self._closure = _compact(self._templates.closure)
        self._closure_split = {k: _split(v) for k, v in self._templates.closure.items() if v}
        written = (*self.rules, *self.axiom_rules)
        self._program = Program([_without_implied_types(r, self._closure) for r in written],
                                [c.rule for c in self._constraints.values()], derivation_rules=written)
        self._triggered = frozenset(self._program.forward) | frozenset(self._program.checks)
        starts: dict[str, list[tuple[Key, Any]]] = {}  # per constraint: the atoms a check may start from
        for k, trigs in self._program.checks.items():
            for trig in trigs:
                starts.setdefault(trig.rule.label, []).append((k, trig))
        self._check_starts = tuple(starts.values())
        ps, po = self._program.lookups()
        for src, st in (x for v in self._templates.sources.values() for x in v):
            if src[0] == "P":
                bound = {st.subj} | (set() if st.obj_is_const else {st.obj})
                if not (S in bound and O in bound):
                    (ps if S in bound else po).add(src[1])
        self._index = Index(frozenset(ps), frozenset(po))
        self._asserted: set[Triple] = set()
        # counts built by the first update (`_ensure_support`): materialisation does not need them
        self._support: dict[Triple, int] | None = None
        self._cache: tuple[frozenset[Triple], frozenset[Triple]] | None = None
        for t in abox:
            if t.__class__ is not tuple or len(t) != 3 or t[0].__class__ is not str or t[1].__class__ is not str or (
                    t[2].__class__ is not str and t[2].__class__ is not Lit):
                _check_triple(t)  # the slow, exact test (subclasses pass); it raises on anything else
        self._asserted.update(abox)
        if closure is None:
            conflicts = self._materialise(self._asserted)
        else:
            self._index.add_all(self._asserted)
            self._index.add_all(t for t in closure if t not in self._asserted)
            conflicts = []
        self._program.replan_backward(written, self._fanout())
        if conflicts:
            raise InconsistentOntologyError(
                f"the asserted facts are inconsistent: {conflicts[0].reason}"
                + (f" (and {len(conflicts) - 1} more)" if len(conflicts) > 1 else ""), tuple(conflicts))

    # ------------------------------------------------------------------ reading
    def asserted(self) -> frozenset[Triple]:
        """The asserted A-box facts (the T-box triples are in `tbox()`)."""
        return self._snapshot()[0]

    def inferred(self) -> frozenset[Triple]:
        """Entailed individual facts that are not asserted."""
        return self._snapshot()[1]

    def asserted_facts(self) -> Iterator[Triple]:
        """The asserted facts one by one, without the frozenset `asserted()` keeps."""
        return iter(self._asserted)

    def inferred_facts(self) -> Iterator[Triple]:
        """The inferred facts one by one, without the frozenset `inferred()` keeps."""
        asserted = self._asserted
        return (t for t in self._index.facts if t not in asserted)

    def inferred_count(self) -> int:
        return len(self._index.facts) - len(self._asserted)

    def tbox(self) -> frozenset[Triple]:
        return self._tbox

    def holds(self, t: Triple) -> bool:
        return t in self._index.facts

    def is_asserted(self, t: Triple) -> bool:
        return t in self._asserted

    def why(self, t: Triple) -> tuple[str, tuple[Triple, ...]] | None:
        """One derivation of an inferred fact: (rule or axiom label, premises); None if not inferred."""
        if t not in self._index.facts or t in self._asserted:
            return None
        return self._derivation(t)

    def _snapshot(self) -> tuple[frozenset[Triple], frozenset[Triple]]:
        if self._cache is None:
            asserted = frozenset(self._asserted)
            self._cache = (asserted, frozenset(self._index.facts - asserted))
        return self._cache

    # ------------------------------------------------------------------ updating
    def apply(self, add: Iterable[Triple] = (), remove: Iterable[Triple] = ()) -> Delta:
        """Remove then add asserted facts; returns the change of the inferred facts, or the conflicts
        (and then nothing changed)."""
        add_l, rem_l = list(add), list(remove)
        for t in (*add_l, *rem_l):
            _check_triple(t)
            if is_schema_triple(t, self.schema.schema_nodes):
                raise SchemaChangeError(
                    f"{_show(t)} changes the T-box (classes, properties, their axioms or SWRL rules); "
                    "apply() only changes individuals: build a new Reasoner from the changed T-box")
        adds = set(add_l)
        rem_eff = [t for t in dict.fromkeys(rem_l) if t in self._asserted and t not in adds]
        for t in rem_l:
            if t not in self._asserted and t in self._index.facts and t not in adds:
                raise NotAssertedError(f"{_show(t)} is inferred, not asserted; remove the facts it follows "
                                       f"from ({self._explain(t)})")
        add_eff = [t for t in dict.fromkeys(add_l) if t not in self._asserted]
        if not rem_eff and not add_eff:
            return Delta()
        self._ensure_support()
        self._cache = None
        before: dict[Triple, bool] = {}  # fact -> was it inferred before this update
        for t in rem_eff:
            before[t] = False
            self._asserted.discard(t)
            self._count(t, -1)
        for t in add_eff:
            before.setdefault(t, t in self._index.facts)
            self._asserted.add(t)
            self._count(t, +1)
        deleted = self._overdelete(rem_eff)
        for t in deleted:
            before.setdefault(t, True)
            self._index.remove(t)
        again = [t for t in deleted if self._derivation(t) is not None]
        added, conflicts = self._insert(again + add_eff)
        for t in added:
            before.setdefault(t, False)
        if conflicts:
            for t in added:
                self._index.remove(t)
            for t in deleted:
                self._index.add(t)
            for t in add_eff:
                self._asserted.discard(t)
                self._count(t, -1)
            for t in rem_eff:
                self._asserted.add(t)
                self._count(t, +1)
            return Delta(conflicts=tuple(conflicts))
        facts, asserted = self._index.facts, self._asserted
        now = {t: (t in facts and t not in asserted) for t in before}
        return Delta(added=frozenset(t for t, w in before.items() if now[t] and not w),
                     removed=frozenset(t for t, w in before.items() if w and not now[t]))

    # ------------------------------------------------------------------ machinery
    def _count(self, t: Triple, delta: int) -> None:
        """Support from the asserted facts through single-premise T-box steps (the fact itself included)."""
        sup = self._ensure_support()
        steps = self._closure.get(("T", t[2]) if t[1] == RDF_TYPE else ("P", t[1]))
        for f in (t, *self._instances(t, steps)) if steps else (t,):
            n = sup.get(f, 0) + delta
            if n:
                sup[f] = n
            else:
                del sup[f]

    @staticmethod
    def _instances(t: Triple, steps: tuple[tuple[bool, str, int, object], ...]) -> list[Triple]:
        s, _, o = t
        out: list[Any] = []
        for from_s, pred, kind, const in steps:
            subj = s if from_s else o
            if subj.__class__ is Lit:
                continue
            out.append((subj, pred, const if kind == 0 else s if kind == 1 else o))
        return out

    def _consequences(self, t: Triple, key: Key | None = None) -> list[Triple]:
        if key is None:
            key = key_of(t)
        steps = self._steps.get(key)
        out = self._instances(t, steps) if steps else []
        triggers = self._program.forward.get(key)
        if triggers:
            index = self._index
            s, _, o = t
            for trig in triggers:
                plan = trig.plan
                env = plan.bind(s, o)
                if env is not None:
                    for heads in plan.solve(index, env):
                        out.extend(heads)
        return out

    def _insert(self, seeds: list[Triple]) -> tuple[list[Triple], list[Conflict]]:
        """Add `seeds` and forward-chain. A root fact (a seed or a rule's head) brings its whole T-box
        closure at once; the facts of that closure then only need the rules and checks they trigger."""
        index, facts = self._index, self._index.facts
        added: list[Triple] = []
        conflicts: dict[tuple[str, frozenset[Triple]], Conflict] = {}
        queue: list[tuple[Triple, bool]] = []
        for t in seeds:
            if t not in facts:
                index.add(t)
                added.append(t)
                queue.append((t, True))
        checks, forward, closure, triggered = (self._program.checks, self._program.forward, self._closure,
                                               self._triggered)
        instances = self._instances
        while queue:
            t, root = queue.pop()
            key: Key = ("T", t[2]) if t[1] == RDF_TYPE else ("P", t[1])
            if root:
                steps = closure.get(key)
                if steps:
                    for h in instances(t, steps):
                        if h not in facts:
                            index.add(h)
                            added.append(h)
                            if (("T", h[2]) if h[1] == RDF_TYPE else ("P", h[1])) in triggered:
                                queue.append((h, False))
            c = checks.get(key)
            if c:
                for trig in c:
                    env = trig.plan.bind(t[0], t[2])
                    if env is not None:
                        for body in trig.plan.solve(index, env):
                            conflicts.setdefault((trig.rule.label, frozenset(body)), self._conflict(trig.rule, body))
            f = forward.get(key)
            if f:
                s, _, o = t
                for trig in f:
                    plan = trig.plan
                    env = plan.bind(s, o)
                    if env is None:
                        continue
                    for heads in plan.solve(index, env):
                        for h in heads:
                            if h not in facts:
                                index.add(h)
                                added.append(h)
                                queue.append((h, True))
        return added, list(conflicts.values())

    def _closure_bulk(self, roots: set[Triple]) -> set[Triple]:
        """The roots and their T-box closures (`_instances` of each) as one set, made by key: each
        subject's (object's) constant steps once, however many facts bring them."""
        split = self._closure_split
        groups: dict[Key, list[Triple]] = {}
        for t in roots:
            groups.setdefault(("T", t[2]) if t[1] == RDF_TYPE else ("P", t[1]), []).append(t)
        out = set(roots)
        for key, group in groups.items():
            c = split.get(key)
            if c is None:
                continue
            on_s, on_o, copies = c
            if on_s:
                subjects = {t[0] for t in group}
                out.update([(x, p, k) for x in subjects for p, k in on_s])
            if on_o:
                objects = {o for t in group if isinstance(o := t[2], str)}
                out.update([(x, p, k) for x in objects for p, k in on_o])
            for from_s, p, kind in copies:
                if from_s:
                    out.update([(t[0], p, t[0] if kind == 1 else t[2]) for t in group])
                else:
                    out.update([(o, p, t[0] if kind == 1 else o) for t in group if isinstance(o := t[2], str)])
        return out

    def _ensure_support(self) -> dict[Triple, int]:
        """The support counts of the asserted facts (what `_count(t, +1)` per fact would give)."""
        if self._support is None:
            with _gc_paused():
                self._support = self._count_support()
        return self._support

    def _fanout(self) -> dict[tuple[str, bool], float]:
        """The average number of objects per subject (True) and subjects per object (False) of each
        indexed predicate, for ordering the re-derivation plans."""
        out: dict[tuple[str, bool], float] = {}
        for known_s, table in ((True, self._index.ps), (False, self._index.po)):
            for p, d in table.items():
                out[(p, known_s)] = sum(map(len, d.values())) / len(d) if d else 0.0
        ps_preds, po_preds = self._index.indexed()
        for p in ps_preds:
            out.setdefault((p, True), 0.0)
        for p in po_preds:
            out.setdefault((p, False), 0.0)
        return out

    def _count_support(self) -> dict[Triple, int]:
        """`_count(t, +1)` for every asserted fact at once, grouped by key."""
        support = collections.Counter(self._asserted)
        groups: dict[Key, list[Triple]] = {}
        for t in self._asserted:
            groups.setdefault(("T", t[2]) if t[1] == RDF_TYPE else ("P", t[1]), []).append(t)
        for key, group in groups.items():
            c = self._closure_split.get(key)
            if c is None:
                continue
            on_s, on_o, copies = c
            for end, steps in ((0, on_s), (2, on_o)):
                if steps:
                    for x, n in collections.Counter(e for t in group if isinstance(e := t[end], str)).items():
                        for p, k in steps:
                            support[(x, p, k)] += n
            for from_s, p, kind in copies:
                support.update([(sub, p, t[0] if kind == 1 else t[2]) for t in group
                                if isinstance(sub := t[0] if from_s else t[2], str)])
        return dict(support)

    def _materialise(self, seeds: set[Triple]) -> list[Conflict]:
        """The whole closure from an empty index, a set at a time: a round's root facts bring their
        T-box closures at once, then the new facts fire their rules, whose heads are the next round's
        roots. The constraints are checked once on the fixpoint, each from its body atom with the
        fewest facts (a disjointness of Robot and Place starts from the 4 robots, not the 152
        places). The same facts and conflicts as `_insert`, with less work per fact."""
        index, facts = self._index, self._index.facts
        triggered, checks, forward = self._triggered, self._program.checks, self._program.forward
        by_key: dict[Key, list[Triple]] = {}  # the facts of every key some constraint starts from
        roots = seeds - facts
        while roots:
            new = self._closure_bulk(roots)
            new -= facts
            index.add_all(new)
            roots = set()
            for t in new:
                key = ("T", t[2]) if t[1] == RDF_TYPE else ("P", t[1])
                if key not in triggered:
                    continue
                if key in checks:
                    by_key.setdefault(key, []).append(t)
                s, _, o = t
                for trig in forward.get(key, ()):
                    env = trig.plan.bind(s, o)
                    if env is None:
                        continue
                    for heads in trig.plan.solve(index, env):
                        for h in heads:
                            if h not in facts:
                                roots.add(h)
        conflicts: dict[tuple[str, frozenset[Triple]], Conflict] = {}
        for options in self._check_starts:
            key, trig = min(options, key=lambda kt: len(by_key.get(kt[0], ())))
            for t in by_key.get(key, ()):
                env = trig.plan.bind(t[0], t[2])
                if env is not None:
                    for body in trig.plan.solve(index, env):
                        conflicts.setdefault((trig.rule.label, frozenset(body)), self._conflict(trig.rule, body))
        return list(conflicts.values())

    def _overdelete(self, removed: list[Triple]) -> list[Triple]:
        facts, sup = self._index.facts, self._ensure_support()
        deleted: dict[Triple, None] = {}
        stack = [t for t in removed if t in facts and t not in sup]
        deleted.update(dict.fromkeys(stack))
        while stack:
            for h in self._consequences(stack.pop()):
                if h in facts and h not in deleted and h not in sup:
                    deleted[h] = None
                    stack.append(h)
        return list(deleted)

    def _derivation(self, t: Triple) -> tuple[str, tuple[Triple, ...]] | None:
        """One derivation of `t` from the current facts in one step, or None."""
        s, _, o = t
        key = key_of(t)
        index = self._index
        for src, st in self._templates.sources.get(key, ()):
            bind: dict[str, Any] = {st.subj: s}
            if st.obj_is_const:
                if st.obj != o:
                    continue
            elif st.obj in bind and bind[st.obj] != o:
                continue
            else:
                bind[str(st.obj)] = o
            if src[0] == "T":
                prem = (bind[S], RDF_TYPE, src[1])
                if prem in index.facts:
                    return _step_label(src, key), (prem,)
                continue
            ps, po = bind.get(S), bind.get(O)
            p = src[1]
            if ps is not None and po is not None:
                if (ps, p, po) in index.facts:
                    return _step_label(src, key), ((ps, p, po),)
            elif ps is not None:
                objs = index.ps.get(p, {}).get(ps)
                if objs:
                    return _step_label(src, key), ((ps, p, next(iter(objs))),)
            elif po is not None:
                subs = index.po.get(p, {}).get(po)
                if subs:
                    return _step_label(src, key), ((next(iter(subs)), p, po),)
        for trig in self._program.backward.get(key, ()):
            env = trig.plan.bind(s, o)
            if env is not None:
                found = trig.plan.solve(index, env, limit=1)
                if found:
                    return trig.rule.label, found[0]
        return None

    def _explain(self, t: Triple) -> str:
        d = self._derivation(t)
        return f"{d[0]} from {'; '.join(_show(p) for p in d[1])}" if d else "no derivation found"

    def _conflict(self, rule: Rule, body: tuple[Triple, ...]) -> Conflict:
        c = self._constraints[rule.label]
        flags = tuple(b in self._asserted for b in body)
        parts = []
        for b, a in zip(body, flags, strict=True):
            parts.append(f"{_show(b)} ({'asserted' if a else 'inferred: ' + self._explain(b)})")
        reason = f"{' and '.join(parts)} contradict {rule.label}"
        return Conflict(c.kind, rule.label, body, flags, reason)


def _without_implied_types(rule: Rule, closure: dict[Key, tuple[tuple[bool, str, int, object], ...]]) -> Rule:
    """The rule without body class atoms that another body atom entails through the T-box (a
    property's domain or range, a subclass): `canWorkingAt(?r, ?p)` brings `Place(?p)` into the
    facts in the same step, so testing `Place(?p)` again only costs (Rule 1 loses three of six
    atoms). Matches, heads and the fixpoint are unchanged; an atom is dropped only while another
    atom that stays implies it."""
    body = list(rule.body)
    for atom in list(body):
        if atom.p != RDF_TYPE or isinstance(atom.o, Var) or not isinstance(atom.s, Var):
            continue
        for other in body:
            if other is atom:
                continue
            key: Key = ("T", other.o) if other.p == RDF_TYPE else ("P", other.p)
            if other.p == RDF_TYPE and isinstance(other.o, Var):
                continue
            ends = [(True, other.s)] + ([(False, other.o)] if other.p != RDF_TYPE else [])
            steps = closure.get(key, ())
            if any(var == atom.s and (from_s, RDF_TYPE, 0, atom.o) in steps for from_s, var in ends):
                body.remove(atom)
                break
    return rule if len(body) == len(rule.body) else dataclasses.replace(rule, body=tuple(body))


_Split = tuple[list[tuple[str, Term]], list[tuple[str, Term]], list[tuple[bool, str, int]]]


def _split(steps: tuple[Step, ...]) -> _Split:
    """One key's closure steps for the batch paths: constants on the subject, constants on the
    object, and copies (subject from S?, predicate, 1 object S / 2 object O)."""
    on_s = [(st.pred, st.obj) for st in steps if st.obj_is_const and st.subj == S]
    on_o = [(st.pred, st.obj) for st in steps if st.obj_is_const and st.subj != S]
    copies = [(st.subj == S, st.pred, 1 if st.obj == S else 2) for st in steps if not st.obj_is_const]
    return on_s, on_o, copies


def _compact(table: dict[Key, tuple[Step, ...]]) -> dict[Key, tuple[tuple[bool, str, int, object], ...]]:
    """Steps as plain tuples for the inner loop: (subject from S?, predicate, 0 const / 1 S / 2 O, const)."""
    return {k: tuple((st.subj == S, st.pred, 0 if st.obj_is_const else 1 if st.obj == S else 2,
                      st.obj if st.obj_is_const else None) for st in v) for k, v in table.items()}


def _step_label(src: Key, dst: Key) -> str:
    def name(k: Key) -> str:
        return local(k[1])
    return f"T-box: {name(src)} entails {name(dst)}"


def _show(t: Triple) -> str:
    s, p, o = t
    if p == RDF_TYPE:
        return f"{local(s)} a {local(str(o))}"
    return f"{local(s)} {local(p)} {o.lexical if isinstance(o, Lit) else local(o)}"


def _check_triple(t: object) -> None:
    if not (isinstance(t, tuple) and len(t) == 3 and isinstance(t[0], str) and isinstance(t[1], str)
            and isinstance(t[2], (str, Lit))):
        raise ReasonerError(f"not a triple (subject IRI, predicate IRI, IRI or Lit): {t!r}")
