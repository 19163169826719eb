"""Memory of a process and of the processes it started, from /proc (Linux): peak resident set
(VmHWM) and current resident set (VmRSS), in MB; and the CPU time a process used."""

from __future__ import annotations

import os
import time
from pathlib import Path

__all__ = ["status_kb", "descendants", "tree_memory", "cpu_seconds", "tree_cpu_seconds", "wait_idle"]


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process so far: its work, whatever else loads the machine."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)


def tree_cpu_seconds(pid: int) -> float:
    """`cpu_seconds` of a process and of every live process it started (gone ones count 0)."""
    total = 0.0
    for p in (pid, *descendants(pid)):
        try:
            total += cpu_seconds(p)
        except (OSError, IndexError, ValueError):
            continue
    return total


def wait_idle(pid: int, *, window_s: float = 0.5, share: float = 0.05, timeout_s: float = 60.0) -> float | None:
    """Until a process and those it started use less than `share` of a core over `window_s` (what
    a service does after its start, done); the seconds waited, or None at `timeout_s`."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        c0, w0 = tree_cpu_seconds(pid), time.monotonic()
        time.sleep(window_s)
        if tree_cpu_seconds(pid) - c0 < share * (time.monotonic() - w0):
            return round(time.monotonic() - t0, 2)
    return None


def status_kb(pid: int, field: str) -> int:
    """A `kB` field of /proc/<pid>/status (0 when the process is gone or has no such field)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return 0
    for line in text.splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def descendants(pid: int) -> list[int]:
    """Every descendant of `pid` (each thread's children, recursively)."""
    out: list[int] = []
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except OSError:
        return out
    for t in tasks:
        try:
            kids = [int(c) for c in (t / "children").read_text().split()]
        except OSError:
            continue
        for k in kids:
            out += [k, *descendants(k)]
    return out


def tree_memory(pid: int, *, children: bool = True) -> dict[str, float]:
    """`peak_mb` / `rss_mb` of the process itself and, with `children`, `children` (how many it
    started, recursively) and `children_peak_mb` (the sum of their peaks)."""
    out = {"peak_mb": round(status_kb(pid, "VmHWM") / 1024, 1), "rss_mb": round(status_kb(pid, "VmRSS") / 1024, 1)}
    kids = descendants(pid) if children else []
    if kids:
        out["children"] = len(kids)
        out["children_peak_mb"] = round(sum(status_kb(k, "VmHWM") for k in kids) / 1024, 1)
    return out
