"""What the demo and `tosmnav scenarios` print fits in 120 columns."""

from __future__ import annotations

import contextlib
import io

from schemas.robot import EventStatus, TaskEvent, TaskEventKind, TaskOutcome, TaskResult
from tosmnav.demo import _report_run, _Watcher
from tosmnav.scenarios import SCENARIOS, print_scenarios

WIDTH = 120


def _wide(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if len(ln) > WIDTH]


def test_the_scenario_table_fits() -> None:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert print_scenarios([]) == 0
    assert "(in parentheses: the paper's figure" in out.getvalue()
    assert _wide(out.getvalue()) == []


def test_an_executed_delivery_with_a_replan_fits() -> None:
    sc = next(s for s in SCENARIOS if s.name == "delivery")
    goto = [("goto_place", "nrlab04_1", f"road{i}", f"road{i + 1}") for i in range(1, 30)]
    result = TaskResult(robot="nrlab04_1", task_id="t", outcome=TaskOutcome.SUCCEEDED, place="road17",
                        behaviors_done=(("get_stuff", "nrlab04_1", "stuff1"), *goto), replans=1,
                        planned_duration=567.0, sim_duration=700.0)
    w = _Watcher()
    w.events = [TaskEvent(robot="nrlab04_1", task_id="t", seq=1, kind=TaskEventKind.PLANNED,
                          status=EventStatus.SOLVED_OPTIMAL),
                TaskEvent(robot="nrlab04_1", task_id="t", seq=2, kind=TaskEventKind.FAILURE, sim_time=200.0,
                          reason="blocked", subject="road3")]
    w.result = result
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        _report_run(sc, w)
    assert "behaviors executed: get_stuff; road1 road2;" in out.getvalue()
    assert "road29 road30" in out.getvalue()
    assert _wide(out.getvalue()) == []
