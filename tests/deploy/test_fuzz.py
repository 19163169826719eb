"""The short fuzz run of CI: a few hundred hostile payloads to every key of a running site (knowledge,
planner and, when it exists, the robot gateway as processes). Every one gets an error reply or a
refusal, no process dies and no stored fact changes (bench/bench_fuzz.py is the long run)."""

from __future__ import annotations

from bench import bench_fuzz


def test_short_fuzz_run_breaks_nothing() -> None:
    out = bench_fuzz.run(quick=True, seed=7, n=400)
    assert out["violation_count"] == 0, out["violations"]
    assert out["facts_unchanged"], (out["added"], out["removed"])
    assert out["revision"][0] == out["revision"][1]
    assert all(code == 0 for code in out["exit_codes"].values()), out["exit_codes"]
    assert out["sent"] == 400 and sum(out["outcomes"].values()) == 400
