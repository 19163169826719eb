"""Which site a service loads: `resolve_site(spec)` turns a name, a file or a generator size into the
A-box Turtle text.

    resolve_site("paper")        # services/knowledge/data/paper_site.ttl (the paper's site)
    resolve_site("skku")         # services/knowledge/data/skku.ttl (section 5.4)
    resolve_site("my_site.ttl")  # any Turtle A-box file
    resolve_site("x10")          # generated, about 10x the paper site ("x100": 100x)
    resolve_site("gen:buildings=3,floors=4,rooms=10,grid=6x7,seed=42")

Unknown specs raise `SiteNotFound` (code NOT_FOUND) listing what is available.
"""

from __future__ import annotations

import dataclasses
import pathlib

from schemas.errors import ErrorCode, TosmError

from .sitegen import generate
from .sitegen.turtle import render

__all__ = ["Site", "SiteNotFound", "resolve_site", "available", "DATA_DIR"]

DATA_DIR = pathlib.Path(__file__).resolve().parent / "data"
_NAMED = {
    "paper": ("paper_site.ttl", "the experiment site of Joo et al. 2022 (sections 3 and 5): building1-3 "
                                "and outdoor1, 114 objects, 152 places, 4 robots"),
    "minimal": ("minimal.ttl", "a minimal complete site: two floors, an elevator, a room behind a door, 1 robot "
                               "(the site author's example in services/knowledge/data/README.md)"),
    "skku": ("skku.ttl", "the SKKU corporate collaboration center (section 5.4): 7 floors, 3 elevators, "
                         "cafe1, 20 objects, 62 places, 1 robot"),
}


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Site:
    name: str
    turtle: str  # the A-box; it owl:imports the TOSM T-box
    description: str


class SiteNotFound(TosmError, LookupError):
    code = ErrorCode.NOT_FOUND


def available() -> tuple[str, ...]:
    return (*_NAMED, *generate.SIZES, "gen:buildings=N,floors=N,rooms=N,elevators=N,grid=WxH,objects=N,seed=N",
            "<path>.ttl")


def _not_found(spec: str, why: str) -> SiteNotFound:
    return SiteNotFound(f"no site {spec!r}: {why}; available: {', '.join(available())}")


def check_site(text: str, source: str) -> None:
    """Validate a site an author wrote (services/knowledge/validate.py): refuse it with every error,
    each with its line and fix; log the warnings."""
    from services.common.logs import get_logger, kv

    from .validate import SiteInvalid, format_findings, validate_site

    findings = validate_site(text)
    errors = [f for f in findings if f.severity == "error"]
    for w in (f for f in findings if f.severity == "warning"):
        get_logger("knowledge").warning("site warning", extra=kv(site=source, line=w.line, finding=str(w)))
    if errors:
        shown = format_findings(errors[:20], source) + (f"\n... and {len(errors) - 20} more" if len(errors) > 20 else "")
        raise SiteInvalid(f"{source} is not a valid TOSM site ({len(errors)} errors; `tosmnav validate {source}` "
                          f"lists them all):\n{shown}")


def resolve_site(spec: str) -> Site:
    spec = spec.strip()
    if spec in _NAMED:
        filename, description = _NAMED[spec]
        path = DATA_DIR / filename
        try:
            return Site(name=spec, turtle=path.read_text(encoding="utf-8"), description=description)
        except OSError as exc:
            raise _not_found(spec, f"cannot read {path} ({exc.strerror})") from None
    if spec in generate.SIZES or spec.startswith("gen:"):
        try:
            params = generate.SIZES.get(spec) or generate.parse_params(spec[4:])
        except generate.GenSpecError as exc:
            raise _not_found(spec, str(exc)) from None
        name = spec if spec in generate.SIZES else params.name
        return Site(name=name, turtle=render(generate.build(params)),
                    description=f"generated site {params.name}")
    path = pathlib.Path(spec).expanduser()
    if spec.endswith(".ttl") or path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise _not_found(spec, f"cannot read the file ({exc.strerror})") from None
        check_site(text, str(path))
        return Site(name=path.stem, turtle=text, description=f"Turtle A-box from {path}")
    raise _not_found(spec, "not a site name, a generator size or a .ttl file")
