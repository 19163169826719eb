"""Limits checked on SPARQL text before any parser sees it.

Oxigraph's SPARQL parser and its algebra passes recurse once per nesting level and once per
operand of a chained operator: 2,500 nested groups or 20,000 nested parentheses overflow the
stack and kill the process (SIGSEGV, no exception). So a small lexer, which skips strings, IRIs
and comments, measures the nesting depth of `{}`, `()` and `[]`, counts the tokens, and finds the
keywords `SERVICE` and `LOAD` (federation and remote loading reach other hosts: off unless the
site allows them for listed IRIs). It never parses SPARQL itself and is linear in the text.
"""

from __future__ import annotations

import dataclasses
import re

from schemas import ErrorCode, TosmError

__all__ = ["SparqlLimits", "Lexed", "lex", "check", "LimitError"]


class LimitError(TosmError):
    """A request over a configured limit (its code says which kind: too_large, forbidden, ...)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SparqlLimits:
    """What one SPARQL request may ask of the service; the site's operator sets them (flags of
    `tosmnav knowledge`), a reader can only ask for less (selector parameter `timeout`)."""

    max_bytes: int = 256 * 1024
    max_depth: int = 64
    max_tokens: int = 20_000
    timeout_s: float = 10.0
    max_result_bytes: int = 32 * 1024 * 1024
    update_timeout_s: float = 30.0
    allow_service: tuple[str, ...] = ()  # IRIs (or prefixes ending in / or #) SERVICE may call
    allow_load: tuple[str, ...] = ()  # IRIs (or prefixes ending in / or #) LOAD may fetch

    def __post_init__(self) -> None:
        for name in ("max_bytes", "max_depth", "max_tokens", "max_result_bytes"):
            if getattr(self, name) < 1:
                raise ValueError(f"SPARQL limit {name} must be at least 1, not {getattr(self, name)}")
        for name in ("timeout_s", "update_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SPARQL limit {name} must be positive, not {getattr(self, name)}")


@dataclasses.dataclass(frozen=True)
class Lexed:
    depth: int
    tokens: int
    service: tuple[str, ...]  # the target of each SERVICE: an IRI (without <>), or the raw token
    load: tuple[str, ...]  # the source of each LOAD


# as the SPARQL grammar has them: IRIREF (with UCHAR escapes), names with PN_LOCAL_ESC escapes
_IRI = re.compile(r'<(?:[^<>"{}|^`\\\x00-\x20]|\\u[0-9A-Fa-f]{4}|\\U[0-9A-Fa-f]{8})*>')
_LOCAL = r"(?:[\w\-.:%]|\\[_~.\-!$&'()*+,;=/?#@%])*"
_NAME = re.compile(rf"[^\W\d][\w\-.]*(?::{_LOCAL})?|:{_LOCAL}|[?$]\w+|\d[\d.]*(?:[eE][+\-]?\d+)?", re.UNICODE)
_OPEN = "{(["
_CLOSE = "})]"


def _string_end(text: str, i: int) -> int:
    """The index after the string literal that starts at `i` (or the end of text if unterminated)."""
    q = text[i]
    if text.startswith(q * 3, i):
        j = text.find(q * 3, i + 3)
        while j != -1 and _escaped(text, j):
            j = text.find(q * 3, j + 1)
        return len(text) if j == -1 else j + 3
    j = i + 1
    n = len(text)
    while j < n:
        c = text[j]
        if c == "\\":
            j += 2
            continue
        if c == q or c in "\r\n":
            return j + 1
        j += 1
    return n


def _escaped(text: str, j: int) -> bool:
    k, n = j - 1, 0
    while k >= 0 and text[k] == "\\":
        k, n = k - 1, n + 1
    return n % 2 == 1


def lex(text: str) -> Lexed:
    """Depth, token count and SERVICE/LOAD targets of a SPARQL text, strings/IRIs/comments skipped."""
    depth = max_depth = tokens = 0
    service: list[str] = []
    load: list[str] = []
    pending: list[str] | None = None  # after SERVICE/LOAD: the list the next IRI or name goes to
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in " \t\r\n":
            i += 1
            continue
        if c == "#":
            j = text.find("\n", i)
            i = n if j == -1 else j + 1
            continue
        tokens += 1
        if c in "'\"":
            i = _string_end(text, i)
            continue
        if c == "<":
            m = _IRI.match(text, i)
            if m:
                if pending is not None:
                    pending.append(m.group()[1:-1])
                    pending = None
                # where the parser reads `<` as less-than, this "IRI" is code: count its openers (only,
                # so that closers in a real IRI cannot hide depth) to stay on the safe side
                opened = sum(m.group().count(o) for o in _OPEN)
                if opened:
                    depth += opened
                    max_depth = max(max_depth, depth)
                i = m.end()
                continue
            i += 1
            continue
        if c in _OPEN:
            depth += 1
            max_depth = max(max_depth, depth)
            i += 1
            continue
        if c in _CLOSE:
            depth = max(depth - 1, 0)
            i += 1
            continue
        m = _NAME.match(text, i)
        if m:
            word = m.group()
            upper = word.upper()
            if pending is not None and upper not in ("SILENT",):
                pending.append(word)
                pending = None
            elif upper == "SERVICE":
                pending = service
            elif upper == "LOAD":
                pending = load
            i = m.end()
            continue
        i += 1
    if pending is not None:
        pending.append("")
    return Lexed(max_depth, tokens, tuple(service), tuple(load))


def _allowed(target: str, allow: tuple[str, ...]) -> bool:
    return any(target == a or (a.endswith(("/", "#")) and target.startswith(a)) for a in allow)


def check(text: str, limits: SparqlLimits, *, what: str = "query") -> Lexed:
    """Refuse a text over a limit, or one that calls a SERVICE or LOADs from an IRI the site does
    not allow, with a typed error that says which limit and how to change it."""
    size = len(text.encode("utf-8"))
    if size > limits.max_bytes:
        raise LimitError(f"SPARQL {what} of {size} bytes exceeds the limit of {limits.max_bytes} bytes "
                         "(the site's --sparql-max-bytes)", ErrorCode.TOO_LARGE)
    lexed = lex(text)
    if lexed.depth > limits.max_depth:
        raise LimitError(f"SPARQL {what} nests {{}}, () or [] {lexed.depth} deep; the limit is {limits.max_depth} "
                         "(the site's --sparql-max-depth)", ErrorCode.TOO_LARGE)
    if lexed.tokens > limits.max_tokens:
        raise LimitError(f"SPARQL {what} has {lexed.tokens} tokens; the limit is {limits.max_tokens} "
                         "(the site's --sparql-max-tokens)", ErrorCode.TOO_LARGE)
    for keyword, targets, allow, flag in (("SERVICE", lexed.service, limits.allow_service, "--sparql-allow-service"),
                                          ("LOAD", lexed.load, limits.allow_load, "--sparql-allow-load")):
        for target in targets:
            if not _allowed(target, allow):
                shown = f"<{target}>" if target and not target.startswith(("?", "$")) else (target or "(nothing)")
                raise LimitError(f"SPARQL {keyword} {shown[:200]} is not allowed on this site: {keyword} is off unless "
                                 f"the knowledge service lists the IRI with {flag}", ErrorCode.FORBIDDEN)
    return lexed
