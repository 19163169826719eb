"""Run the main job again and again beside CPU burners and count the passes.

    python -m tosmnav.soak --runs 10 --burners 2 --out out/soak

A loaded machine is where shutdown and timing bugs show: each run is `tosmnav demo` in its own
process while `--burners` processes spin on a core each (started here and killed by pid). Exit 0
only when every run passed; each failed run's output stays in its directory.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["soak", "main", "cpu_burners", "slowest_shutdown"]

SHUTDOWN_TARGET_MS = 5000.0  # every service stops within 5 s of its stop signal, beside the burners


@contextmanager
def cpu_burners(n: int = 2) -> Iterator[list[subprocess.Popen[bytes]]]:
    """`n` processes spinning on a core each, so that what runs beside them is starved as on a loaded
    machine; killed by pid on exit. The soak runs, the shutdown tests and the benchmarks use it."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()


def slowest_shutdown(run_dir: Path) -> tuple[float, str]:
    """The longest `shutdown_ms` any service logged under `run_dir` ("stopped" lines of
    services.common.lifecycle), and which log it is in; (0.0, "") when none stopped cleanly."""
    worst = (0.0, "")
    for log in sorted(run_dir.rglob("*.log")):
        for line in log.read_text(errors="replace").splitlines():
            if '"shutdown_ms"' not in line:
                continue
            try:
                ms = float(json.loads(line)["shutdown_ms"])
            except (ValueError, KeyError, TypeError):
                continue
            if ms > worst[0]:
                worst = (ms, str(log.relative_to(run_dir)))
    return worst


def soak(runs: int, burners: int, out: Path, timeout: float = 1800.0) -> int:
    out.mkdir(parents=True, exist_ok=True)
    passed, worst = 0, 0.0
    with cpu_burners(burners):
        for i in range(1, runs + 1):
            run_dir = out / f"run-{i:02d}"
            run_dir.mkdir(parents=True, exist_ok=True)
            t0 = time.monotonic()
            with open(run_dir / "demo.out", "wb") as log:
                try:
                    code = subprocess.run([sys.executable, "-m", "tosmnav", "demo", "--out", str(run_dir)],
                                          stdout=log, stderr=subprocess.STDOUT, timeout=timeout).returncode
                except subprocess.TimeoutExpired:
                    code = -1
            ms, where = slowest_shutdown(run_dir)
            slow = ms > SHUTDOWN_TARGET_MS
            passed += code == 0 and not slow
            verdict = "passed" if code == 0 else f"FAILED (exit {code}; see {run_dir / 'demo.out'})"
            if slow:
                verdict = f"FAILED (a shutdown over {SHUTDOWN_TARGET_MS / 1e3:.0f} s)"
            worst = max(worst, ms)
            print(f"run {i}/{runs}: {verdict} in {time.monotonic() - t0:.0f} s; slowest shutdown {ms:.0f} ms"
                  + (f" ({where})" if where else ""), flush=True)
    print(f"{passed} of {runs} runs passed beside {burners} CPU burners; slowest shutdown {worst:.0f} ms "
          f"(target < {SHUTDOWN_TARGET_MS:.0f} ms)")
    return 0 if passed == runs else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tosmnav.soak", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10, help="how many demo runs (default: 10)")
    ap.add_argument("--burners", type=int, default=2, help="CPU-spinning processes beside them (default: 2)")
    ap.add_argument("--out", type=Path, default=Path("out/soak"), help="one directory per run here")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds one run may take")
    args = ap.parse_args(argv)
    return soak(args.runs, args.burners, args.out, args.timeout)


if __name__ == "__main__":
    sys.exit(main())
