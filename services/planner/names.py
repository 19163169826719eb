"""A two-way map between model names (TOSM local names) and PDDL-safe names.

PDDL names are case-insensitive and must match `[a-z][a-z0-9_-]*`; planners lower-case them.
A name that is already safe maps to itself (`corridor11`), so plans read like the paper's
listings. Other names are sanitised, and collisions (after lower-casing, with keywords, or with
another sanitised name) get a numeric suffix; names are assigned in sorted order, so the map is a
deterministic function of the set of names and one-to-one by construction.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Final

from .errors import PlannerError

__all__ = ["NameMap", "RESERVED"]

_SAFE: Final = re.compile(r"[a-z][a-z0-9_-]*\Z")  # \Z: "$" would let a final newline through
RESERVED: Final = frozenset({
    "and", "or", "not", "imply", "exists", "forall", "when", "at", "over", "all", "start", "end",
    "define", "domain", "problem", "either", "object", "number", "total-time", "duration",
    "minimize", "maximize", "increase", "decrease", "assign",
    # the domain's own types, so an object never shadows a type name
    "locatable", "place", "robot", "stuff", "leafplace", "doorway", "elevator",
})


def _sanitise(name: str) -> str:
    s = re.sub(r"[^a-z0-9_-]", "_", name.lower())
    if not s or not s[0].isalpha():
        s = "n_" + s
    return s


@dataclass(frozen=True)
class NameMap:
    """model name <-> PDDL name; build with `NameMap.build(names)`."""

    to_pddl: Mapping[str, str] = field(default_factory=dict)
    to_model: Mapping[str, str] = field(default_factory=dict)

    @staticmethod
    def build(names: Iterable[str]) -> NameMap:
        unique = sorted(set(names))
        fwd: dict[str, str] = {}
        used: set[str] = set(RESERVED)
        # safe names first, so a safe name never loses its own spelling to a sanitised one
        safe = [n for n in unique if _SAFE.match(n) and n not in RESERVED]
        for n in safe:
            fwd[n] = n
            used.add(n)
        for n in unique:
            if n in fwd:
                continue
            base = _sanitise(n)
            cand, k = base, 2
            while cand in used:
                cand, k = f"{base}_{k}", k + 1
            fwd[n] = cand
            used.add(cand)
        back = {v: k for k, v in fwd.items()}
        if len(back) != len(fwd):  # cannot happen; guards the invariant the planner relies on
            raise PlannerError("name map is not one-to-one")
        return NameMap(to_pddl=fwd, to_model=back)

    def pddl(self, name: str) -> str:
        return self.to_pddl[name]

    def model(self, pddl_name: str) -> str:
        """Model name of a PDDL name as a planner may print it (any case)."""
        return self.to_model[pddl_name.lower()]
