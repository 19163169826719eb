"""Regenerate the key and message tables of schemas/README.md: `python -m schemas.readme`."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from . import REGISTRY, Keys

README = Path(__file__).parent / "README.md"


def key_table() -> str:
    rows = [f"| `{i.key}` | {i.kind} | {i.payload} | {i.encoding} | {i.declared_by} |" for i in Keys().table()]
    return "\n".join(["| key | kind | payload | encoding | declared by |", "|---|---|---|---|---|", *rows])


def type_table() -> str:
    rows = []
    for name, cls in sorted(REGISTRY.items()):
        doc = (cls.__doc__ or "").strip().splitlines()
        rows.append(f"| `{name}` | {cls.VERSION} | [{name}.schema.json](json/{name}.schema.json) | "
                    f"{doc[0] if doc else ''} |")
    return "\n".join(["| type | version | JSON Schema | about |", "|---|---|---|---|", *rows])


def render(text: str) -> str:
    for tag, body in (("keys", key_table()), ("types", type_table())):
        text = re.sub(rf"<!-- {tag} -->.*?<!-- /{tag} -->", f"<!-- {tag} -->\n{body}\n<!-- /{tag} -->", text,
                      flags=re.S)
    return text


if __name__ == "__main__":
    README.write_text(render(README.read_text()))
    sys.stdout.write(f"rewrote the tables of {README}\n")
