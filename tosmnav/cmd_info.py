"""`tosmnav info FILE.mcap`: what a recording holds — its site, time span, channels with their
message counts and encodings, and the tasks it saw end (from the robots' and the fleet's final
events). Reads recordings whose recorder was killed too (services/common/replay.py)."""

from __future__ import annotations

import argparse
import collections
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["register", "cmd_info", "summary"]


def register(sub: Any, zenoh_args: Callable[..., None]) -> None:
    del zenoh_args  # offline: no bus
    p = sub.add_parser("info", help="summarise a recording: channels, counts, time span, tasks")
    p.add_argument("file", type=Path, help="an MCAP file written by `tosmnav record` or the demo")
    p.set_defaults(func=cmd_info)


def summary(path: Path) -> list[str]:
    from schemas import DecodeError, ErrorCode, TosmError, decode_any
    from schemas.fleet import FleetEvent
    from schemas.robot import TaskEvent
    from services.common.replay import read_metadata, read_recording

    if not path.is_file():
        raise TosmError(f"no recording {path}", ErrorCode.NOT_FOUND)
    items = read_recording(path)
    meta = read_metadata(path)
    counts: collections.Counter[tuple[str, str]] = collections.Counter()
    tasks: dict[str, tuple[str, str, str, str]] = {}  # key -> task, robot, state, the rest
    for r in items:
        counts[(r.topic, r.schema or r.encoding)] += 1
        if not r.encoding.startswith("application/msgpack") or not (r.topic.endswith("/events") or "/fleet/events/" in r.topic):
            continue
        try:
            msg = decode_any(r.data)
        except DecodeError:
            continue
        if isinstance(msg, TaskEvent) and msg.final and msg.result is not None:
            res = msg.result
            tasks[f"{msg.robot}/{msg.task_id}"] = (
                msg.task_id, msg.robot, res.outcome.value, f"{len(res.behaviors_done)} behaviors, {res.replans} re-plans, "
                f"{res.sim_duration:.0f} s simulated" + (f" — {res.reason}" if res.reason else ""))
        elif isinstance(msg, FleetEvent) and msg.final:
            tasks[f"fleet/{msg.task_id}"] = (msg.task_id, msg.robot or "-", msg.state.value,
                                             "(fleet)" + (f" — {msg.reason}" if msg.reason else ""))
    span = (items[-1].log_time - items[0].log_time) / 1e9 if items else 0.0
    head = f"{path}: {len(items)} messages over {span:.1f} s"
    if meta:
        head += "; " + ", ".join(f"{k} {v}" for k, v in sorted(meta.items()))
    lines = [head, f"channels ({len(counts)}):"]
    width = max((len(t) for t, _s in counts), default=0)
    for (topic, schema), n in sorted(counts.items()):
        lines.append(f"  {n:>7}  {topic:<{width}}  {schema}")
    lines.append(f"tasks that ended ({len(tasks)}):")
    rows = [tasks[k] for k in sorted(tasks)]
    w = [max((len(r[i]) for r in rows), default=0) for i in range(3)]
    lines.extend(f"  {t:<{w[0]}}  {r:<{w[1]}}  {st:<{w[2]}}  {rest}" for t, r, st, rest in rows)
    return lines


def cmd_info(args: argparse.Namespace) -> int:
    print("\n".join(summary(args.file)))
    return 0
