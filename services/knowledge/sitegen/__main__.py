"""Regenerate the site files: `python -m services.knowledge.sitegen paper|skku|all [--out DIR]`, or
write a generated site: `python -m services.knowledge.sitegen gen "buildings=3,floors=4" --out x.ttl`.
The builders overwrite the files in services/knowledge/data/ (hand edits there are lost)."""

from __future__ import annotations

import argparse
import pathlib
import sys

from . import generate, paper, skku
from .turtle import render

DATA = pathlib.Path(__file__).resolve().parent.parent / "data"
_FILES = {"paper": ("paper_site.ttl", paper.build), "skku": ("skku.ttl", skku.build)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m services.knowledge.sitegen", description=__doc__)
    ap.add_argument("what", choices=("paper", "skku", "all", "gen"))
    ap.add_argument("params", nargs="?", default="", help="for gen: x10, x100 or buildings=3,floors=4,...")
    ap.add_argument("--out", type=pathlib.Path, help="directory (paper/skku/all) or file (gen)")
    args = ap.parse_args(argv)
    if args.what == "gen":
        try:
            params = generate.SIZES.get(args.params) or generate.parse_params(args.params)
        except generate.GenSpecError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        text = render(generate.build(params))
        out = args.out or pathlib.Path(f"{params.name}.ttl")
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out} ({len(text)} bytes)")
        return 0
    for key in ("paper", "skku") if args.what == "all" else (args.what,):
        filename, builder = _FILES[key]
        out = (args.out or DATA) / filename
        out.write_text(render(builder()), encoding="utf-8")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
