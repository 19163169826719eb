"""The machine's own two-core ratio (bench/machine.py), as bench_scaleout reports it beside its legs."""

from __future__ import annotations

import os

import pytest

from bench import machine


def test_the_kernel_does_work_in_proportion_to_its_time() -> None:
    short, long = machine.kernel(0.05), machine.kernel(0.2)
    assert 0 < short < long


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two cores")
def test_one_process_then_two_each_on_its_own_core() -> None:
    cores = sorted(os.sched_getaffinity(0))
    out = machine.two_over_one(cores, seconds=0.3, rounds=2)
    assert out["cores"] == cores[:2] and len(out["ratios"]) == 2
    assert all(o > 0 for o in out["one_per_s"]) and all(t > 0 for t in out["two_per_s"])
    assert all(r == round(t / o, 2) for r, o, t in zip(out["ratios"], out["one_per_s"], out["two_per_s"], strict=True))
    assert out["ratio_min"] <= out["ratio_p50"] <= out["ratio_max"]


def test_one_core_gives_no_ratio() -> None:
    assert machine.two_over_one([0], seconds=0.1) == {"cores": [0], "ratios": [], "ratio_p50": None}


def test_the_scaleout_ceiling_is_the_cores_left_to_the_replicas_over_one_replicas_cores() -> None:
    from bench.bench_scaleout import _ceiling

    leg = "x10_mixed_by_robot_key"
    res = {"cores": [0, 1],
           "one": {f"{leg}_cpu_share": {"knowledge": 0.12, "planner1": 0.89, "clients": 0.3}},
           "two": {f"{leg}_cpu_share": {"knowledge": 0.14, "planner1": 0.56, "planner2": 0.79, "clients": 0.33}}}
    line = _ceiling(res, leg)
    assert line is not None
    assert "1.82 of the 2 cores" in line and "0.47" in line and "x1.72" in line  # (2 - 0.47) / 0.89
    assert _ceiling({"cores": [0, 1], "one": {}, "two": {}}, leg) is None


def test_a_scaleout_round_where_a_neighbour_took_a_core_is_not_counted() -> None:
    from bench.bench_scaleout import counted_rounds, had_two_cores, over_rounds

    assert had_two_cores(2.02, 1.95) and had_two_cores(None, None) and had_two_cores(2.9, 1.7)
    assert not had_two_cores(2.02, 1.24) and not had_two_cores(1.5, 2.0)
    rounds = [{"one_per_s": 476.0, "two_per_s": 831.1, "any": [500.0, 760.0], "counted": had_two_cores(2.02, 2.0)},
              {"one_per_s": 468.8, "two_per_s": 430.0, "any": [480.0, 400.0], "counted": had_two_cores(2.0, 1.24)}]
    assert counted_rounds(rounds) == rounds[:1]
    assert over_rounds(counted_rounds(rounds)) == 1.75 and over_rounds(rounds) == 1.33  # (831.1 + 430) / (476 + 468.8)
    assert over_rounds(counted_rounds(rounds), "any") == 1.52
    none = [dict(r, counted=False) for r in rounds]
    assert counted_rounds(none) == none  # none counted: every round, as measured
    assert over_rounds([]) is None


def test_the_scaleout_figure_is_the_median_of_the_rounds_ratios() -> None:
    from bench.bench_scaleout import median_over_rounds, over_rounds

    # the failing CI's two rounds and a third: a round that a neighbour slowed between its checks
    # does not carry the figure with it, as a sum over the rounds does
    rounds = [{"one_per_s": 560.0, "two_per_s": 935.0, "two_over_one": 1.67, "any": 1.5},
              {"one_per_s": 570.0, "two_per_s": 838.0, "two_over_one": 1.47, "any": 1.4},
              {"one_per_s": 550.0, "two_per_s": 951.0, "two_over_one": 1.73, "any": 1.6}]
    assert median_over_rounds(rounds) == 1.67
    assert median_over_rounds(rounds, "any") == 1.5
    assert over_rounds(rounds) == 1.62  # 2724 / 1680
    assert median_over_rounds(rounds[:2]) == 1.57  # two rounds: their mean
    assert median_over_rounds([]) is None
    assert median_over_rounds([{"two_over_one": None}]) is None  # a round with no plans of one replica
