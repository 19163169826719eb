"""Every benchmark in one command, and the report: `python -m bench [--quick] [--out DIR]`.

Runs each `bench/bench_*.py` module's `run(quick)` in turn (a failing benchmark is reported, the
others still run), writes `DIR/results.json` and `DIR/REPORT.md` (tables and an SVG plot), and shows
progress per case on stderr: a rich live display on a terminal, plain lines in a log (progress.py).
`--quick` is the short mode CI runs.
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

from . import progress
from .report import write_report

MODULES = ("bench_knowledge", "bench_reasoning", "bench_scenarios", "bench_patrol", "bench_planner", "bench_reliability",
           "bench_perception", "bench_load", "bench_scaleout", "bench_replicas", "bench_fuzz", "bench_consistency", "bench_fleet",
           "bench_fleet_run", "bench_campus", "bench_console")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the short mode (CI)")
    ap.add_argument("--out", type=Path, default=Path("bench/report"))
    ap.add_argument("--only", default="", help="comma-separated module names")
    ap.add_argument("--progress", choices=("auto", "rich", "plain"), default="auto",
                    help="auto: a live display on a terminal, plain lines otherwise")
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
    with progress.installed(progress.reporter(args.progress)) as rep:
        for i, (name, mod) in enumerate(available):
            rep.module(name, i, len(available))
            start = time.monotonic()
            try:
                res = mod.run(quick=args.quick)
                results["benches"][name] = {"ok": True, "seconds": round(time.monotonic() - start, 1), "result": res}
            except Exception as exc:  # noqa: BLE001 - one benchmark's failure must not hide the others
                failures += 1
                results["benches"][name] = {"ok": False, "seconds": round(time.monotonic() - start, 1),
                                            "error": f"{type(exc).__name__}: {exc}",
                                            "traceback": traceback.format_exc()}
            rep.module_done(name, results["benches"][name]["ok"], results["benches"][name]["seconds"])
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=1, default=str))
    report = write_report(results, available, args.out)
    print(f"wrote {report} ({len(available) - failures}/{len(available)} benchmarks ran)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
