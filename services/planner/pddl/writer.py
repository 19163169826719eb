"""PDDL text of a problem: rendered to an `IO[str]` through a `NameMap` (model names -> PDDL-safe
names); a string is a thin wrapper. Output is deterministic (sorted objects, facts and fluents)."""

from __future__ import annotations

import io
from collections.abc import Iterable
from typing import IO

from ..names import NameMap
from .problem import PddlProblem
from .statics import Atom

__all__ = ["fmt_number", "name_map", "pddl_atom", "write_problem_head", "write_problem", "problem_text"]


def fmt_number(v: float) -> str:
    s = f"{float(v):.6f}".rstrip("0").rstrip(".")
    return s if s not in ("", "-0") else "0"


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
