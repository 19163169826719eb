"""Structured logging: one JSON object per line on stderr. Configured by mains, never at import."""

from __future__ import annotations

import json
import logging
import sys
import time
from typing import Any, TextIO

__all__ = ["setup_logging", "get_logger", "kv"]


class _JsonFormatter(logging.Formatter):
    """One JSON object per record; `service` (the process's service) goes on every line."""

    def __init__(self, service: str = "") -> None:
        super().__init__()
        self.service = service

    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "ts": round(record.created, 6),
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        if self.service:
            out["service"] = self.service
        extra = getattr(record, "kv", None)
        if isinstance(extra, dict):
            out.update(extra)
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def setup_logging(level: str = "info", service: str = "", stream: TextIO | None = None) -> None:
    """Log JSON lines at `level` to `stream` (stderr when None), each naming `service`."""
    handler = logging.StreamHandler(stream if stream is not None else sys.stderr)
    handler.setFormatter(_JsonFormatter(service))
    root = logging.getLogger("tosmnav")
    root.handlers[:] = [handler]
    root.setLevel(level.upper())
    root.propagate = False
    logging.Formatter.converter = time.gmtime


def get_logger(name: str) -> logging.Logger:
    return logging.getLogger(f"tosmnav.{name}")


def kv(**fields: Any) -> dict[str, Any]:
    """`log.info("msg", extra=kv(robot=..., ms=...))`."""
    return {"kv": fields}
