"""SWRL rules from their W3C RDF encoding (swrl:Imp, AtomList, ClassAtom, ... as Protégé writes them)."""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Iterable

from ..terms import Lit, Triple
from ..vocab import RDF_TYPE, RDFS, SWRL, SWRLB
from .errors import RuleCompileError, UnsupportedAxiomError
from .model import Arg, Atom, Builtin, Rule, RuleOrigin, Var
from .schema import rdf_list

__all__ = ["read_rules", "BUILTINS"]

BUILTINS = frozenset({"lessThan", "greaterThan", "lessThanOrEqual", "greaterThanOrEqual", "equal", "notEqual"})


def read_rules(triples: Iterable[Triple]) -> list[Rule]:
    """All swrl:Imp rules in `triples`, in natural label order ("Rule 2" before "Rule 10")."""
    spo: dict[str, dict[str, list[str | Lit]]] = defaultdict(lambda: defaultdict(list))
    imps: list[str] = []
    variables: set[str] = set()
    for s, p, o in triples:
        spo[s][p].append(o)
        if p == RDF_TYPE and o == SWRL + "Imp":
            imps.append(s)
        elif p == RDF_TYPE and o == SWRL + "Variable":
            variables.add(s)
    rules = [_rule(spo, variables, node) for node in imps]
    return sorted(rules, key=lambda r: _natural(r.label))


def _natural(label: str) -> list[object]:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", label)]


def _one(spo: dict[str, dict[str, list[str | Lit]]], node: str, prop: str, what: str) -> str | Lit:
    vals = spo.get(node, {}).get(prop, [])
    if len(vals) != 1:
        raise RuleCompileError(f"{what}: expected one {prop.rsplit('#', 1)[-1]} on {node}, found {len(vals)}")
    return vals[0]


def _rule(spo: dict[str, dict[str, list[str | Lit]]], variables: set[str], node: str) -> Rule:
    labels = spo.get(node, {}).get(RDFS + "label", [])
    comments = spo.get(node, {}).get(RDFS + "comment", [])
    label = labels[0].lexical if labels and isinstance(labels[0], Lit) else node
    where = f"rule {label!r}"

    def arg(a: str | Lit) -> Arg:
        if isinstance(a, str) and a in variables:
            name = re.split(r"[#/:]", a)[-1] or a
            return Var(name)
        return a

    def atoms(list_head: str | Lit) -> tuple[list[Atom], list[Builtin]]:
        try:
            items = rdf_list(spo, list_head)
        except UnsupportedAxiomError as e:
            raise RuleCompileError(f"{where}: {e}") from None
        out_atoms: list[Atom] = []
        out_builtins: list[Builtin] = []
        for item in items:
            if isinstance(item, Lit):
                raise RuleCompileError(f"{where}: a literal where an atom was expected")
            kinds = {str(t) for t in spo.get(item, {}).get(RDF_TYPE, [])}
            if SWRL + "ClassAtom" in kinds:
                c = _one(spo, item, SWRL + "classPredicate", where)
                if not isinstance(c, str) or c.startswith("_:"):
                    raise RuleCompileError(f"{where}: class atoms must name a class, not an expression")
                out_atoms.append(Atom(arg(_one(spo, item, SWRL + "argument1", where)), RDF_TYPE, c))
            elif kinds & {SWRL + "IndividualPropertyAtom", SWRL + "DatavaluedPropertyAtom"}:
                p = _one(spo, item, SWRL + "propertyPredicate", where)
                s = arg(_one(spo, item, SWRL + "argument1", where))
                if isinstance(s, Lit):
                    raise RuleCompileError(f"{where}: a literal as the subject of {p}")
                out_atoms.append(Atom(s, str(p), arg(_one(spo, item, SWRL + "argument2", where))))
            elif SWRL + "BuiltinAtom" in kinds:
                b = str(_one(spo, item, SWRL + "builtin", where))
                op = b[len(SWRLB):] if b.startswith(SWRLB) else b
                if op not in BUILTINS:
                    raise RuleCompileError(f"{where}: built-in {b} is not supported (only {', '.join(sorted(BUILTINS))})")
                args = tuple(arg(a) for a in rdf_list(spo, _one(spo, item, SWRL + "arguments", where)))
                if len(args) != 2:
                    raise RuleCompileError(f"{where}: swrlb:{op} takes 2 arguments, got {len(args)}")
                out_builtins.append(Builtin(op, args))
            else:
                raise RuleCompileError(f"{where}: atom kind {sorted(kinds) or 'untyped'} is not supported")
        return out_atoms, out_builtins

    body, builtins = atoms(_one(spo, node, SWRL + "body", where))
    head, head_builtins = atoms(_one(spo, node, SWRL + "head", where))
    if head_builtins or not head:
        raise RuleCompileError(f"{where}: the head must be one or more class or property atoms")
    bound = {a for at in body for a in (at.s, at.o) if isinstance(a, Var)}
    for b in builtins:
        free = [str(a) for a in b.args if isinstance(a, Var) and a not in bound]
        if free:
            raise RuleCompileError(f"{where}: built-in {b.op} uses {', '.join(free)}, bound by no body atom")
    for at in head:
        free = [str(a) for a in (at.s, at.o) if isinstance(a, Var) and a not in bound]
        if free:
            raise RuleCompileError(f"{where}: head variable {', '.join(free)} does not occur in the body (unsafe rule)")
    rule = Rule(label, "", tuple(body), tuple(builtins), tuple(head), RuleOrigin.SWRL, node)
    text = comments[0].lexical if comments and isinstance(comments[0], Lit) else rule.render()
    return Rule(label, text, rule.body, rule.builtins, rule.head, RuleOrigin.SWRL, node)
