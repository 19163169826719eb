"""Every benchmark in one command, and the report: `python -m bench [--quick] [--out DIR]`.

Runs each `bench/bench_*.py` module's `run(quick)` in turn (a failing benchmark is reported, the
others still run), writes `DIR/results.json`, `DIR/REPORT.md` and PNG plots, and prints a progress
bar on stderr. `--quick` is the short mode CI runs.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from .report import write_report

MODULES = ("bench_knowledge", "bench_reasoning", "bench_scenarios", "bench_planner", "bench_reliability",
           "bench_perception", "bench_load", "bench_scaleout", "bench_fuzz", "bench_consistency", "bench_fleet")


def _bar(i: int, n: int, label: str, t0: float) -> None:
    width = 30
    done = int(width * i / n)
    sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] {i}/{n} {label:<22} {time.monotonic() - t0:6.0f} s")
    sys.stderr.flush()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the short mode (CI)")
    ap.add_argument("--out", type=Path, default=Path("bench/report"))
    ap.add_argument("--only", default="", help="comma-separated module names")
    args = ap.parse_args(argv)
    wanted = [m for m in MODULES if not args.only or m in args.only.split(",")]
    available = []
    for name in wanted:
        try:
            available.append((name, importlib.import_module(f"bench.{name}")))
        except ImportError as exc:
            print(f"{name}: not available ({exc})", file=sys.stderr)
    results: dict[str, Any] = {"quick": args.quick, "started": time.strftime("%Y-%m-%d %H:%M:%S"), "benches": {}}
    failures = 0
    t0 = time.monotonic()
    for i, (name, mod) in enumerate(available):
        _bar(i, len(available), name, t0)
        start = time.monotonic()
        try:
            res = mod.run(quick=args.quick)
            results["benches"][name] = {"ok": True, "seconds": round(time.monotonic() - start, 1), "result": res}
        except Exception as exc:  # noqa: BLE001 - one benchmark's failure must not hide the others
            failures += 1
            results["benches"][name] = {"ok": False, "seconds": round(time.monotonic() - start, 1),
                                        "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
    _bar(len(available), len(available), "done", t0)
    sys.stderr.write("\n")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=1, default=str))
    report = write_report(results, available, args.out)
    print(f"wrote {report} ({len(available) - failures}/{len(available)} benchmarks ran)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
