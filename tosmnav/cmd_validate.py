"""`tosmnav validate FILE.ttl`: a site author's check, the one every load of a site file runs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register"]


def register(sub: Any, _zenoh_args: Any) -> None:
    p = sub.add_parser("validate", help="check a site's Turtle file: unknown terms, required data, ranges, "
                                        "door states, connectivity (each with its line and a fix)",
                       epilog="example: tosmnav validate services/knowledge/data/minimal.ttl")
    p.add_argument("file", type=Path, help="the site's Turtle A-box (it imports the TOSM ontology)")
    p.add_argument("--no-shapes", action="store_true", help="skip the SHACL shapes (terms and connectivity only)")
    p.set_defaults(func=_validate)


def _validate(args: argparse.Namespace) -> int:
    from schemas import ErrorCode, TosmError
    from services.knowledge.validate import format_findings, validate_site

    try:
        text = Path(args.file).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise TosmError(f"cannot read {args.file}: {getattr(exc, 'strerror', None) or exc}",
                        ErrorCode.NOT_FOUND) from None
    findings = validate_site(text, shapes=not args.no_shapes)
    errors = sum(f.severity == "error" for f in findings)
    if findings:
        print(format_findings(findings, str(args.file)))
    print(f"{args.file}: {errors} errors, {len(findings) - errors} warnings")
    return 1 if errors else 0
