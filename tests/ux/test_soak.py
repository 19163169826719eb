"""The soak's verdict reads the services' own shutdown times from their logs."""

from __future__ import annotations

import json
from pathlib import Path

from tosmnav.soak import slowest_shutdown


def _line(**kv: object) -> str:
    return json.dumps({"ts": 1.0, "level": "info", "logger": "tosmnav.lifecycle", **kv})


def test_the_slowest_shutdown_of_any_service_log_is_found(tmp_path: Path) -> None:
    (tmp_path / "logs" / "tosm").mkdir(parents=True)
    (tmp_path / "logs" / "fleet").mkdir(parents=True)
    (tmp_path / "logs" / "tosm" / "knowledge.log").write_text(
        "\n".join([_line(msg="ready"), _line(msg="stopped", service="knowledge", shutdown_ms=83.7)]) + "\n")
    (tmp_path / "logs" / "fleet" / "planner.log").write_text(
        "not json \"shutdown_ms\" at all\n" + _line(msg="stopped", service="planner", shutdown_ms=2410.5) + "\n")
    assert slowest_shutdown(tmp_path) == (2410.5, "logs/fleet/planner.log")


def test_no_clean_stop_logged_is_zero(tmp_path: Path) -> None:
    (tmp_path / "a.log").write_text(_line(msg="ready") + "\n")
    assert slowest_shutdown(tmp_path) == (0.0, "")
