"""Log lines are JSON objects that carry the service of the process and the record's fields."""

from __future__ import annotations

import io
import json
import logging
from collections.abc import Iterator

import pytest

from services.common import logs


@pytest.fixture
def stream() -> Iterator[io.StringIO]:
    root = logging.getLogger("tosmnav")
    saved = (root.handlers[:], root.level, root.propagate)
    yield io.StringIO()
    root.handlers[:], root.level, root.propagate = saved[0], saved[1], saved[2]


def test_every_line_names_the_service_and_keeps_the_fields(stream: io.StringIO) -> None:
    logs.setup_logging("info", service="planner", stream=stream)
    logs.get_logger("planner").info("plan made", extra=logs.kv(robot="r1", ms=12.5))
    logs.get_logger("bus").debug("below the level")
    lines = [json.loads(x) for x in stream.getvalue().splitlines()]
    assert len(lines) == 1
    (line,) = lines
    assert line["service"] == "planner" and line["logger"] == "tosmnav.planner" and line["msg"] == "plan made"
    assert (line["robot"], line["ms"], line["level"]) == ("r1", 12.5, "info")


def test_without_a_service_there_is_no_service_field(stream: io.StringIO) -> None:
    logs.setup_logging("debug", stream=stream)
    logs.get_logger("x").debug("hello")
    (line,) = [json.loads(x) for x in stream.getvalue().splitlines()]
    assert "service" not in line and line["level"] == "debug"
