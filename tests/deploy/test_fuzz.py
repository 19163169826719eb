"""The short fuzz run of CI: a few hundred hostile payloads to every key of a running site (knowledge,
planner and, when it exists, the robot gateway as processes). Every one gets an error reply or a
refusal, no process dies and no stored fact changes (bench/bench_fuzz.py is the long run).

Then the hostile SPARQL of bench/abuse_cases.py: deep nesting (which overflowed the parser's stack),
a cartesian COUNT, `(<x>|!<x>)+/(<x>|!<x>)+`, 3,000 OPTIONALs, SERVICE to a host that never answers
and LOAD: each gets its error within the time limit, and a plan request and a small query beside the
worst query are both answered while it still runs (a stall would make them wait behind it)."""

from __future__ import annotations

from bench import bench_fuzz


def test_short_fuzz_run_breaks_nothing() -> None:
    out = bench_fuzz.run(quick=True, seed=7, n=400)
    assert out["violation_count"] == 0, out["violations"]
    assert out["facts_unchanged"], (out["added"], out["removed"])
    assert out["revision"][0] == out["revision"][1]
    assert all(code == 0 for code in out["exit_codes"].values()), out["exit_codes"]
    assert out["sent"] == 400 and sum(out["outcomes"].values()) == 400
    abuse = out["abuse"]["cases"]
    assert abuse["2500 nested groups"]["code"] == "too_large" and abuse["LOAD from a silent host"]["code"] == "forbidden"
    assert abuse["cartesian COUNT"]["code"] in ("timeout", "too_large")
    assert abuse["during the worst query"]["plan_status"].startswith("solved")
