"""Perception's exceptions (all `TosmError`s, so they cross the bus as typed error replies)."""

from __future__ import annotations

from schemas import ErrorCode, TosmError

__all__ = ["PerceptionError", "DetectorError", "FrameError"]


class PerceptionError(TosmError):
    code = ErrorCode.INTERNAL


class DetectorError(PerceptionError):
    """A detector that cannot be built: missing model file, bad class list, unreadable graph."""

    code = ErrorCode.BAD_REQUEST


class FrameError(PerceptionError, ValueError):
    """A sensor message whose images do not decode or do not match its intrinsics."""

    code = ErrorCode.BAD_REQUEST
