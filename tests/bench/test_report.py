"""The benchmark runner's per-case progress (plain lines for logs, rich on a terminal) and its
report: tables rather than JSON dumps, and a hand-written SVG plot that is well-formed."""

from __future__ import annotations

import io
import threading
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from bench import progress
from bench.plot import line_chart
from bench.report import figures, write_report


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_plain_lines_per_case_at_most_one_a_second() -> None:
    out, clock = io.StringIO(), Clock()
    rep = progress.PlainReporter(out, every=1.0, clock=clock, heartbeat=None)
    with progress.installed(rep):
        rep.module("bench_x", 1, 4)
        progress.total(4)
        for t, label in ((0.0, "a"), (0.4, "b"), (1.5, "c"), (1.6, "d")):
            clock.t = t
            progress.step(label)  # b is within a second of a: not printed; d is the last: printed
        rep.module_done("bench_x", True, 2.0)
    assert out.getvalue().splitlines() == ["[2/4] bench_x ...", "[2/4] bench_x 1/4 a (0 s)", "[2/4] bench_x 3/4 c (2 s)",
                                           "[2/4] bench_x 4/4 d (2 s)", "[2/4] bench_x ok in 2.0 s"]


def test_a_long_case_still_shows_a_line() -> None:
    class Out(io.StringIO):
        def __init__(self) -> None:
            super().__init__()
            self.still = threading.Event()

        def write(self, text: str) -> int:
            if "still on" in text:
                self.still.set()
            return super().write(text)

    out = Out()
    clock = Clock()
    rep = progress.PlainReporter(out, clock=clock, heartbeat=0.01)
    with progress.installed(rep):
        rep.module("bench_reasoning", 1, 10)
        progress.total(3)
        progress.step("Pellet paper")
        clock.t = 125.0  # two minutes in the same case
        assert out.still.wait(10)
    assert "[2/10] bench_reasoning still on Pellet paper (125 s)" in out.getvalue()


def test_without_a_reporter_the_calls_do_nothing() -> None:
    assert list(progress.cases(range(3))) == [0, 1, 2]
    progress.total(5)
    progress.step("nobody listens")


def test_rich_shows_modules_and_cases() -> None:
    out = io.StringIO()
    rep = progress.reporter("rich", out)
    assert isinstance(rep, progress.RichReporter)
    with progress.installed(rep):
        rep.module("bench_a", 0, 2)
        for _ in progress.cases(["s50", "s150"]):
            pass
        rep.module_done("bench_a", True, 1.0)
        rep.module("bench_b", 1, 2)
        progress.total(None)
        progress.step("first case")
        rep.module_done("bench_b", False, 3.0)
    text = out.getvalue()
    assert "bench_a ok" in text and "bench_b FAILED" in text and "2/2" in text
    assert isinstance(progress.reporter("auto", io.StringIO()), progress.PlainReporter)  # not a terminal


def test_figures_are_tables() -> None:
    res = {"paper": {"asserted": 3339, "ondemand_ms": 1.25, "sparql": {"p50_ms": 2.5, "p90_ms": 4.0}},
           "x10": {"asserted": 33390, "ondemand_ms": 9.5, "sparql": {"p50_ms": 20.0, "p90_ms": 31.0}}}
    lines = figures(res)
    assert lines[:4] == ["| case | asserted | ondemand_ms | sparql.p50_ms | sparql.p90_ms |", "|---|---|---|---|---|",
                         "| paper | 3339 | 1.25 | 2.5 | 4 |", "| x10 | 33390 | 9.5 | 20 | 31 |"]
    unlike = figures({"position": {"mean_m": 0.125, "runs": 30}, "fps": {"hz": 31.5}})
    assert unlike == ["### position", "", "| figure | value |", "|---|---|", "| mean_m | 0.125 |", "| runs | 30 |", "",
                      "### fps", "", "| figure | value |", "|---|---|", "| hz | 31.5 |", ""]
    flat = figures({"rate": 0.9, "ok": True, "note": "a|b", "by_kind": {"a": 1, "b": 2}, "rows": [{"n": 1}, {"n": 2}]})
    assert flat[:5] == ["| figure | value |", "|---|---|", "| rate | 0.9 |", "| ok | yes |", "| note | a\\|b |"]
    assert "### by_kind" in flat and "| a | 1 |" in flat
    assert "### rows" in flat and "| 2 | 2 |" in flat


def test_the_report_has_tables_and_a_well_formed_svg(tmp_path: Path) -> None:
    kn = {"paper": {"asserted": 3339, "ondemand_cold_ms": 9.0, "ondemand_ms": 1.2, "sparql_bundle_ms": 4.0},
          "x10": {"asserted": 33390, "ondemand_cold_ms": 80.0, "ondemand_ms": 10.1, "sparql_bundle_ms": 30.5}}

    class Mod:
        pass

    results: dict[str, Any] = {"quick": True, "started": "2026-01-01 00:00:00", "benches": {
        "bench_knowledge": {"ok": True, "seconds": 1.0, "result": kn},
        "bench_fleet": {"ok": False, "seconds": 0.5, "error": "RuntimeError: no planner"}}}
    path = write_report(results, [("bench_knowledge", Mod()), ("bench_fleet", Mod())], tmp_path)
    text = path.read_text()
    assert "```json" not in text
    assert "| paper | 3339 | 9 | 1.2 | 4 |" in text
    assert "FAILED: RuntimeError: no planner" in text
    assert "![scaling](scaling.svg)" in text
    svg = ET.parse(tmp_path / "scaling.svg").getroot()
    assert svg.tag.endswith("svg")
    assert len([e for e in svg.iter() if e.tag.endswith("polyline")]) == 2  # two series


def test_line_chart_survives_odd_data() -> None:
    for series in ([("one point", [(10.0, 5.0)])], [("zero and negative", [(0.0, 1.0), (-1.0, 2.0), (3.0, 0.0)])],
                   [("linear", [(1.0, 1.0), (2.0, 4.0)])]):
        ET.fromstring(line_chart(series, title="t <&>", x_label="x", y_label="y"))
    ET.fromstring(line_chart([("lin", [(0.0, 0.0), (5.0, 3.0)])], title="t", x_label="x", y_label="y",
                             log_x=False, log_y=False))
