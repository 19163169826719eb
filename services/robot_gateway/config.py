"""The gateway's typed configuration (built by __main__ / the CLI from flags)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["GatewayConfig"]


@dataclass(frozen=True, kw_only=True)
class GatewayConfig:
    driver: str = "sim"
    robots: tuple[str, ...] = ()  # () = every robot of the map
    scenario: Path | str | None = None  # a scenario file, or the name of a bundled one
    seed: int | None = None  # overrides the scenario's
    speedup: float = 20.0  # simulated seconds per wall second; 0 = as fast as possible
    tick: float = 1.0  # simulated seconds between state reports
    max_replans: int = 10
    timeout: float = 30.0  # seconds to wait for the planner and knowledge services
    startup_timeout: float = 60.0  # seconds to wait for the knowledge service at start
    driver_config: str | None = None  # the driver's own settings file (ros2: docs/ros2.md)
    camera_hz: float = 0.0  # simulated RGB-D + ultrasonic frames per simulated second (0: none)
