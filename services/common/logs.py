"""Structured logging: one JSON object per line on stderr. Configured by mains, never at import."""

from __future__ import annotations

import json
import logging
import sys
import time
from typing import Any

__all__ = ["setup_logging", "get_logger", "kv"]


class _JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "ts": round(record.created, 6),
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        extra = getattr(record, "kv", None)
        if isinstance(extra, dict):
            out.update(extra)
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def setup_logging(level: str = "info", service: str = "") -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_JsonFormatter())
    root = logging.getLogger("tosmnav")
    root.handlers[:] = [handler]
    root.setLevel(level.upper())
    root.propagate = False
    if service:
        logging.LoggerAdapter(root, {"kv": {"service": service}})
    logging.Formatter.converter = time.gmtime


def get_logger(name: str) -> logging.Logger:
    return logging.getLogger(f"tosmnav.{name}")


def kv(**fields: Any) -> dict[str, Any]:
    """`log.info("msg", extra=kv(robot=..., ms=...))`."""
    return {"kv": fields}
