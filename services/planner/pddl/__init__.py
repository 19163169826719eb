"""PDDL: the domain (`domain.pddl`, read once), the statics of a planning model, the problem of a
task, its text and its reader, one module each; this package names them all.

`build_problem` makes a `PddlProblem` value in model names from the model's statics and the task;
`write_problem` renders it to an `IO[str]` through a `NameMap`; `parse_problem` reads it back.
"""

from __future__ import annotations

from .domain import ActionSchema, Domain, domain_text, load_domain, parse_domain, typed_list
from .problem import PddlProblem, build_problem
from .reader import parse_plan_steps, parse_problem
from .statics import Atom, Statics, derive_statics, statics_of
from .writer import fmt_number, name_map, pddl_atom, problem_text, write_problem, write_problem_head

__all__ = ["Atom", "PddlProblem", "Domain", "ActionSchema", "Statics", "build_problem", "write_problem",
           "write_problem_head", "pddl_atom", "problem_text", "parse_problem", "parse_plan_steps", "domain_text",
           "load_domain", "parse_domain", "typed_list", "name_map", "fmt_number", "statics_of", "derive_statics",
           "derive_static"]


# the names of the single module this package was split from
derive_static = derive_statics
_static = statics_of
