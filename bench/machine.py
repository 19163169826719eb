"""What two cores of this machine give pure Python work, measured beside a benchmark: the same
fixed kernel (dict, list and sort work, no I/O, no shared memory) in one process pinned to a core,
then in two processes at once, each pinned to a core of its own, as the planner replicas are.

On a shared virtual machine the ratio two/one is not 2: the two virtual cores may share a
physical core, and the neighbours' load changes a core's speed from one second to the next
(seen here: one process's rate varied by a third between runs a few seconds apart, and the ratio
of back-to-back runs from x1.47 to x2.28). So a benchmark that compares one replica with two
reports this ratio, measured right before its own legs, beside its own.

    python -m bench.machine [--seconds 2] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import time
from typing import Any

__all__ = ["kernel", "two_over_one"]


def kernel(seconds: float) -> int:
    """Rounds of the fixed work done in `seconds` of wall time (the process's own core)."""
    n, d = 0, dict[int, int]()
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        for i in range(1000):
            d[i % 97] = d.get(i % 89, 0) + i
        sorted(range(200), key=lambda x: -x)
        n += 1
    return n


def _pinned(core: int, seconds: float, start: Any, q: Any) -> None:
    os.sched_setaffinity(0, {core})
    start.wait()
    q.put(kernel(seconds))


def _rate(cores: list[int], seconds: float) -> float:
    """Rounds per second of the kernel over `cores`, one process pinned to each, started together."""
    ctx = mp.get_context("spawn")  # no fork of a process that may hold a Zenoh session's threads
    q, start = ctx.Queue(), ctx.Event()
    procs = [ctx.Process(target=_pinned, args=(c, seconds, start, q), daemon=True) for c in cores]
    for p in procs:
        p.start()
    time.sleep(0.3)  # every process imported and pinned before the clock starts
    start.set()
    total = sum(q.get(timeout=60.0 + seconds) for _ in procs)
    for p in procs:
        p.join(timeout=10.0)
    return total / seconds


def two_over_one(cores: list[int], seconds: float = 2.0, rounds: int = 3) -> dict[str, Any]:
    """One process then two, `rounds` times alternately: each round's ratio and their median."""
    if len(cores) < 2:
        return {"cores": cores, "ratios": [], "ratio_p50": None}
    ratios, ones, twos = [], [], []
    for _ in range(rounds):
        one = _rate(cores[:1], seconds)
        two = _rate(cores[:2], seconds)
        ones.append(round(one))
        twos.append(round(two))
        ratios.append(round(two / one, 2) if one else 0.0)
    return {"cores": cores[:2], "seconds": seconds, "one_per_s": ones, "two_per_s": twos, "ratios": ratios,
            "ratio_p50": statistics.median(ratios), "ratio_min": min(ratios), "ratio_max": max(ratios)}


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(json.dumps(two_over_one(sorted(os.sched_getaffinity(0)), args.seconds, args.rounds)))


if __name__ == "__main__":
    main()
