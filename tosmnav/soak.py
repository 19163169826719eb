"""Run the main job again and again beside CPU burners and count the passes.

    python -m tosmnav.soak --runs 10 --burners 2 --out out/soak

A loaded machine is where shutdown and timing bugs show: each run is `tosmnav demo` in its own
process while `--burners` processes spin on a core each (started here and killed by pid). Exit 0
only when every run passed; each failed run's output stays in its directory.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["soak", "main", "cpu_burners"]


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


def soak(runs: int, burners: int, out: Path, timeout: float = 1800.0) -> int:
    out.mkdir(parents=True, exist_ok=True)
    passed = 0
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
            passed += code == 0
            verdict = "passed" if code == 0 else f"FAILED (exit {code}; see {run_dir / 'demo.out'})"
            print(f"run {i}/{runs}: {verdict} in {time.monotonic() - t0:.0f} s", flush=True)
    print(f"{passed} of {runs} runs passed beside {burners} CPU burners")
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
