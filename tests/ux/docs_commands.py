"""The commands the documentation names: fenced shell blocks and inline code spans of README.md,
docs/*.md and deploy/README.md, as argv lists with the placeholders a reader fills in made concrete."""

from __future__ import annotations

import dataclasses
import re
import shlex
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ("README.md", "docs/*.md", "deploy/README.md")
PROGRAMS = ("tosmnav", "./run", "python")

__all__ = ["DocCommand", "doc_commands", "ROOT"]


@dataclasses.dataclass(frozen=True)
class DocCommand:
    where: str  # file:line
    text: str  # as written
    argv: tuple[str, ...]  # optional parts dropped, the program first

    def __str__(self) -> str:
        return f"{self.where}: {self.text}"


def _files() -> list[Path]:
    out: list[Path] = []
    for pattern in DOCS:
        out += sorted(ROOT.glob(pattern))
    return out


def _argv(text: str) -> tuple[str, ...] | None:
    text = re.sub(r"\[[^\]]*\]", " ", text)  # [--store DIR]: optional, left out
    text = re.sub(r"^\S+\$\s+", "", text.strip())  # "server$ tosmnav ..." prompts
    try:
        words = shlex.split(text, comments=True)
    except ValueError:
        return None
    words = [w for w in words if w not in ("...", "…")]
    if not words or words[0] not in PROGRAMS or (words[0] == "python" and words[1:2] != ["-m"]):
        return None
    if "|" in words or "&&" in words or ";" in words:
        words = words[:min(words.index(x) for x in ("|", "&&", ";") if x in words)]
    return tuple(words)


def doc_commands() -> list[DocCommand]:
    found: list[DocCommand] = []
    for path in _files():
        rel = path.relative_to(ROOT)
        text = path.read_text()
        lines = text.splitlines()
        fence: str | None = None
        pending, start = "", 0
        for i, line in enumerate(lines, 1):
            if line.startswith("```"):
                fence = line[3:].strip() if fence is None else None
                continue
            if fence is not None and fence in ("bash", "sh", "console", "shell"):
                if not pending:
                    start = i
                pending += line.rstrip().removesuffix("\\") + " "
                if line.rstrip().endswith("\\"):
                    continue
                argv = _argv(pending)
                if argv:
                    found.append(DocCommand(f"{rel}:{start}", pending.strip(), argv))
                pending = ""
        # inline code spans outside fences, which may wrap across lines
        prose = re.sub(r"^```.*?^```", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S | re.M)
        for m in re.finditer(r"`((?:tosmnav|\./run|python -m) [^`]+)`", prose):
            argv = _argv(m.group(1).replace("\n", " "))
            if argv:
                line_no = prose.count("\n", 0, m.start()) + 1
                found.append(DocCommand(f"{rel}:{line_no}", " ".join(m.group(1).split()), argv))
    return found


if __name__ == "__main__":
    for c in doc_commands():
        print(c, "->", c.argv)
