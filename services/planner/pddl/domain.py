"""The planning domain: `domain.pddl` (shipped with the planner, read once) as action schemas and
a type hierarchy, by the planner's own small reader."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources

from ..errors import PddlSyntaxError
from ..sexpr import SExpr, parse_sexpr

__all__ = ["ActionSchema", "Domain", "domain_text", "load_domain", "parse_domain", "typed_list"]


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


@cache
def domain_text() -> str:
    return resources.files("services.planner").joinpath("domain.pddl").read_text(encoding="utf-8")


def typed_list(items: list[SExpr]) -> list[tuple[str, str]]:
    """`a b - t c` -> [(a, t), (b, t), (c, object)]: the typed lists of domains and problems."""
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
            parents = dict(typed_list(part[1:]))
        elif head == ":durative-action":
            fields = {str(part[i]): part[i + 1] for i in range(2, len(part) - 1, 2)}
            dur = fields[":duration"]
            if not (isinstance(dur, list) and len(dur) == 3 and dur[0] == "="):
                raise PddlSyntaxError(f"{part[1]}: duration must be (= ?duration expr)")
            params = fields[":parameters"]
            assert isinstance(params, list)
            actions[str(part[1])] = ActionSchema(
                name=str(part[1]), params=tuple(typed_list(params)), duration=dur[2],
                conditions=_conditions(fields[":condition"]), effect=fields[":effect"])
    return Domain(name=name, parents=parents, actions=actions)


@cache
def load_domain() -> Domain:
    return parse_domain(domain_text())
