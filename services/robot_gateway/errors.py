"""Errors of the robot gateway (one root, typed; expected outcomes are values, not exceptions)."""

from __future__ import annotations

from schemas.errors import ErrorCode, TosmError

__all__ = ["GatewayError", "DriverError", "UnknownAction", "DriverUnavailable", "ScenarioError", "UnknownRobot"]


class GatewayError(TosmError):
    code = ErrorCode.INTERNAL


class DriverError(GatewayError):
    """The driver cannot do what it was asked (misuse, not a world outcome)."""

    code = ErrorCode.BAD_REQUEST


class UnknownAction(DriverError, KeyError):
    code = ErrorCode.BAD_REQUEST


class DriverUnavailable(GatewayError):
    code = ErrorCode.UNAVAILABLE


class ScenarioError(GatewayError, ValueError):
    code = ErrorCode.BAD_REQUEST


class UnknownRobot(GatewayError, KeyError):
    code = ErrorCode.UNKNOWN_ROBOT
