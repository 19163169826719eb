"""The dispatcher's typed configuration (built by the CLI from flags)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["DispatcherConfig"]


@dataclass(frozen=True, kw_only=True)
class DispatcherConfig:
    # simulated seconds per wall second of the dispatcher's clock: the gateway's --speedup, so that
    # estimates are in the seconds the robots report (0 or less: wall seconds)
    speedup: float = 20.0
    timeout: float = 30.0  # seconds to wait for the planner, the knowledge service and a gateway
    startup_timeout: float = 60.0  # seconds to wait for the knowledge service at start
    max_attempts: int = 3  # robots a task is started on before it is given up
    store: Path | None = None  # the SQLite file that keeps the tasks across restarts (None: in memory)
    # plans a submission has in flight at once (over the bus to the planner replicas, which share
    # them by robot), made outside the lock that robot events and other submissions wait on
    plan_width: int = 8
    # the robots' databases for the lower bounds (their geometries) and the site's places read from
    # the knowledge read replicas, each at least at the revision of the map change that made them due
    read_replicas: bool = False
