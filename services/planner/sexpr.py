"""A small reader for the PDDL the planner writes and reads: s-expressions, `;` comments.

Symbols keep their spelling (the domain's predicates are camelCase, as in the paper); callers
compare keywords case-insensitively.
"""

from __future__ import annotations

import re
from typing import Final, TypeAlias

from .errors import PddlSyntaxError

__all__ = ["SExpr", "parse_sexpr", "parse_all"]

SExpr: TypeAlias = str | list["SExpr"]

_TOKEN: Final = re.compile(r";[^\n]*|\(|\)|[^\s()]+")


def parse_all(text: str) -> list[SExpr]:
    """Every top-level expression of `text`."""
    stack: list[list[SExpr]] = [[]]
    for m in _TOKEN.finditer(text):
        tok = m.group()
        if tok[0] == ";":
            continue
        if tok == "(":
            stack.append([])
        elif tok == ")":
            if len(stack) == 1:
                raise PddlSyntaxError(f"unbalanced ')' at offset {m.start()}")
            done = stack.pop()
            stack[-1].append(done)
        else:
            stack[-1].append(tok)
    if len(stack) != 1:
        raise PddlSyntaxError(f"{len(stack) - 1} unclosed '(' at end of input")
    return stack[0]


def parse_sexpr(text: str) -> SExpr:
    """Exactly one expression."""
    exprs = parse_all(text)
    if len(exprs) != 1:
        raise PddlSyntaxError(f"expected one expression, found {len(exprs)}")
    return exprs[0]
