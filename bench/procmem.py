"""Memory of a process and of the processes it started, from /proc (Linux): peak resident set
(VmHWM) and current resident set (VmRSS), in MB; and the CPU time a process used."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["status_kb", "descendants", "tree_memory", "cpu_seconds"]


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process so far: its work, whatever else loads the machine."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)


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
