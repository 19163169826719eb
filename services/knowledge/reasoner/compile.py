"""T-box axioms -> the engine's rules.

Single-premise entailments (subclass, subproperty, inverse, symmetry, domain, range, hasValue) become
`Step` templates applied directly to one fact; their transitive closure (`closure`) is what the
engine counts for the asserted facts, so a fact with asserted support is never over-deleted.
Axioms with several premises (transitivity, `C == A and p value v`) become `Rule`s evaluated by join
plans, like SWRL rules; disjointness becomes constraint rules (rules without a head).
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from typing import Any

from ..terms import Lit
from ..vocab import RDF_TYPE, local
from .model import Atom, ConflictKind, Rule, RuleOrigin, Var
from .schema import Schema

__all__ = ["Key", "Step", "Templates", "compile_templates", "axiom_rules", "Constraint", "constraints"]

Key = tuple[str, Any]  # ("T", class) for a class membership, ("P", property) for a property value
S, O = "S", "O"  # noqa: E741 - the source fact's subject and object in a template


@dataclasses.dataclass(frozen=True, slots=True)
class Step:
    """Derive (subj, pred, obj) from a source fact; subj/obj are S, O or a constant."""

    subj: str
    pred: str
    obj: str | Lit
    obj_is_const: bool = False

    @property
    def key(self) -> Key:
        if self.pred == RDF_TYPE:
            assert isinstance(self.obj, str)
            return ("T", self.obj)
        return ("P", self.pred)


@dataclasses.dataclass(frozen=True)
class Templates:
    step: dict[Key, tuple[Step, ...]]  # one-step consequences per source key
    closure: dict[Key, tuple[Step, ...]]  # all consequences (transitively) per source key
    sources: dict[Key, tuple[tuple[Key, Step], ...]]  # target key -> (source key, step producing it)


def _one_step(schema: Schema) -> dict[Key, list[Step]]:
    steps: dict[Key, list[Step]] = defaultdict(list)
    for c, supers in schema.sub_class.items():
        steps[("T", c)] += [Step(S, RDF_TYPE, sc, True) for sc in sorted(supers) if sc != c]
    for c, values in schema.has_value.items():
        steps[("T", c)] += [Step(S, p, v, True) for p, v in values]
    props = set(schema.object_properties) | set(schema.data_properties) | set(schema.sub_property)
    for p in sorted(props):
        out = steps[("P", p)]
        out += [Step(S, q, O) for q in sorted(schema.sub_property.get(p, ())) if q != p]
        out += [Step(O, q, S) for q in sorted(schema.inverse.get(p, ()))]
        if p in schema.symmetric:
            out.append(Step(O, p, S))
        for union in schema.domain.get(p, ()):
            out += [Step(S, RDF_TYPE, c, True) for c in sorted(_common_supers(schema, union))]
        for union in schema.range.get(p, ()):
            out += [Step(O, RDF_TYPE, c, True) for c in sorted(_common_supers(schema, union))]
    return {k: v for k, v in steps.items() if v}


def _common_supers(schema: Schema, union: tuple[str, ...]) -> frozenset[str]:
    """Named classes every member of the union falls under (for a single class: it and its supers)."""
    sets = [schema.superclasses(c) for c in union]
    return frozenset.intersection(*sets) if sets else frozenset()


def _key_of(subj: str, pred: str, obj: str | Lit) -> Key:
    return ("T", str(obj)) if pred == RDF_TYPE else ("P", pred)


def compile_templates(schema: Schema) -> Templates:
    step = _one_step(schema)
    closure: dict[Key, tuple[Step, ...]] = {}
    for key in step:
        # Symbolic forward chaining from the source fact (S, pred, O).
        src = (S, RDF_TYPE, key[1]) if key[0] == "T" else (S, key[1], O)
        seen: set[tuple[str, str, str | Lit]] = {src}
        frontier: list[tuple[str, str, str | Lit]] = [src]
        while frontier:
            s, p, o = frontier.pop()
            for st in step.get(_key_of(s, p, o), ()):
                ns = s if st.subj == S else o
                no: str | Lit = st.obj if st.obj_is_const else (s if st.obj == S else o)
                if isinstance(ns, Lit) or ns not in (S, O):
                    continue  # a constant subject only arises from a literal; nothing to derive
                new = (ns, st.pred, no)
                if new not in seen:
                    seen.add(new)
                    frontier.append(new)
        seen.discard(src)
        closure[key] = tuple(Step(s, p, o, obj_is_const=p == RDF_TYPE or isinstance(o, Lit) or o not in (S, O))
                             for s, p, o in sorted(seen, key=repr))
    sources: dict[Key, list[tuple[Key, Step]]] = defaultdict(list)
    for key, sts in step.items():
        for st in sts:
            sources[st.key].append((key, st))
    return Templates(step={k: tuple(v) for k, v in step.items()}, closure=closure,
                     sources={k: tuple(v) for k, v in sources.items()})


def axiom_rules(schema: Schema) -> list[Rule]:
    x, y, z = Var("x"), Var("y"), Var("z")
    rules = []
    for p in sorted(schema.transitive):
        rules.append(Rule(f"{local(p)} transitive", f"{local(p)}(?x, ?y) ^ {local(p)}(?y, ?z) -> {local(p)}(?x, ?z)",
                          (Atom(x, p, y), Atom(y, p, z)), (), (Atom(x, p, z),), RuleOrigin.AXIOM))
    for c, names, values in schema.definitions:
        body = tuple(Atom(x, RDF_TYPE, n) for n in names) + tuple(Atom(x, p, v) for p, v in values)
        if len(body) < 2:
            continue  # a single premise is already a Step
        r = Rule(f"{local(c)} definition", "", body, (), (Atom(x, RDF_TYPE, c),), RuleOrigin.AXIOM)
        rules.append(dataclasses.replace(r, text=r.render()))
    return rules


@dataclasses.dataclass(frozen=True)
class Constraint:
    rule: Rule  # head is empty
    kind: ConflictKind


def constraints(schema: Schema) -> list[Constraint]:
    x, y = Var("x"), Var("y")
    out = []
    for p, q in sorted({tuple(sorted(pq)) for pq in schema.disjoint_properties}):
        label = f"{local(p)} owl:propertyDisjointWith {local(q)}"
        out.append(Constraint(Rule(label, label, (Atom(x, p, y), Atom(x, q, y)), (), (), RuleOrigin.CONSTRAINT),
                              ConflictKind.DISJOINT_PROPERTIES))
    for a, b in sorted({tuple(sorted(ab)) for ab in schema.disjoint_classes}):
        label = f"{local(a)} owl:disjointWith {local(b)}"
        out.append(Constraint(Rule(label, label, (Atom(x, RDF_TYPE, a), Atom(x, RDF_TYPE, b)), (), (),
                                   RuleOrigin.CONSTRAINT), ConflictKind.DISJOINT_CLASSES))
    # A domain or range that is a union: an individual whose class is disjoint with every member.
    disjoint = defaultdict(set)
    for a, b in schema.disjoint_classes:
        disjoint[a].add(b)
        disjoint[b].add(a)
    tops = sorted(disjoint)
    for side, table in (("domain", schema.domain), ("range", schema.range)):
        for p, unions in sorted(table.items()):
            for union in unions:
                if len(union) < 2:
                    continue  # a single class: disjointness with it is a disjoint_classes conflict
                for d in tops:
                    if all(_disjoint(schema, disjoint, d, m) for m in union):
                        label = f"{local(p)} rdfs:{side} {' or '.join(local(m) for m in union)}; {local(d)} is disjoint with each"
                        atom = Atom(x, p, y) if side == "domain" else Atom(y, p, x)
                        out.append(Constraint(Rule(label, label, (atom, Atom(x, RDF_TYPE, d)), (), (),
                                                   RuleOrigin.CONSTRAINT), ConflictKind.DOMAIN_RANGE))
    return out


def _disjoint(schema: Schema, disjoint: dict[str, set[str]], d: str, m: str) -> bool:
    sd, sm = schema.superclasses(d), schema.superclasses(m)
    return any(b in sm for a in sd for b in disjoint.get(a, ()))
