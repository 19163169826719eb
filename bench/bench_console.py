"""Console benchmark: event latency from the bus to an open page, and the console's memory under
a steady stream of events.

    python -m bench.bench_console [--quick] [--seconds 1800]

Twelve robots (the fleet scenario's count) each put a `tosm.RobotState` at 10 Hz for 5 s (quick)
or 300 s (full); the console (services/console, its real Zenoh adapter and HTTP server, in this
process) fans them out as Server-Sent Events to a client reading `/api/events`. Each state carries
its send time, so latency is the time from the put to the event's arrival at the client. Target:
p99 < 100 ms. The baseline, measured in the same run, is a plain Zenoh subscriber on the same
key (what the bus alone costs); the ratio says what the console adds. Memory: the process's
resident size in the run's second half against its first (flat: a ratio near 1); `--seconds 1800`
runs the thirty minutes of events.
"""

from __future__ import annotations

import argparse
import array
import json
import statistics
import threading
import time
from typing import Any

import httpx

from schemas import Keys, decode
from schemas.robot import RobotState
from services.common.bus import Publisher
from services.common.lifecycle import open_session
from services.common.matching import wait_linked, wait_subscriber
from services.common.zconfig import ZenohSettings, free_port
from services.console.adapter import ConsoleConfig, bind, console_setup

__all__ = ["run", "report"]

ROBOTS, HZ = 12, 10.0


def _rss_kib() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return round(xs[min(len(xs) - 1, int(q * len(xs)))] * 1e3, 2) if xs else float("nan")


def _stats(xs: list[float]) -> dict[str, Any]:
    return {"n": len(xs), "p50_ms": _pct(xs, 0.5), "p99_ms": _pct(xs, 0.99), "max_ms": _pct(xs, 1.0),
            "mean_ms": round(statistics.fmean(xs) * 1e3, 2) if xs else None}


class _Samples:
    """Latencies in an array allocated before the run: the benchmark's own figures must not grow the
    process whose memory it measures (216,000 floats in a list are ~7 MB, as much as a leak would be)."""

    def __init__(self, n: int) -> None:
        self._a = array.array("d", bytes(8 * n))
        self.n = 0

    def append(self, x: float) -> None:
        if self.n < len(self._a):
            self._a[self.n] = x
            self.n += 1

    def __len__(self) -> int:
        return self.n

    def values(self) -> list[float]:
        return self._a[: self.n].tolist()


def run(quick: bool = False, seconds: float | None = None) -> dict[str, Any]:
    seconds = seconds if seconds is not None else 5.0 if quick else 300.0
    ep = f"tcp/127.0.0.1:{free_port()}"
    keys = Keys("bench_console")
    lock = threading.Lock()
    total = int(seconds * HZ) * ROBOTS
    sse, bus = _Samples(total), _Samples(total)
    all_in = threading.Event()
    with open_session(ZenohSettings(mode="peer", listen=(ep,))) as pub_s, \
            open_session(ZenohSettings(mode="peer", connect=(ep,))) as console_s, \
            open_session(ZenohSettings(mode="peer", connect=(ep,))) as base_s:
        wait_linked(console_s, pub_s)
        wait_linked(base_s, pub_s)
        sock = bind("127.0.0.1", 0)
        url = f"http://127.0.0.1:{sock.getsockname()[1]}"
        handles = console_setup(keys, ConsoleConfig(port=0), sock)(console_s, "bench")

        def on_base(sample: Any) -> None:
            st = decode(bytes(sample.payload.to_bytes()), RobotState)
            with lock:
                bus.append(time.perf_counter() - st.sim_time)

        base = base_s.declare_subscriber(keys.robot("*", "state"), on_base)
        subscribed = threading.Event()

        def read() -> None:
            with httpx.Client(timeout=httpx.Timeout(seconds + 60)) as c, \
                    c.stream("GET", url + "/api/events", params={"types": "robot_state"}) as r:
                for line in r.iter_lines():
                    if line.startswith(":"):
                        subscribed.set()
                    elif line.startswith("data: "):
                        sent = json.loads(line[6:])["sim_time"]
                        with lock:
                            sse.append(time.perf_counter() - sent)
                            if len(sse) >= total:
                                all_in.set()
                                return

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        assert subscribed.wait(30), "the event stream did not open"
        wait_subscriber(pub_s, keys.robot("r0", "state"))
        pub = Publisher(pub_s)
        rss: list[tuple[float, int]] = []
        t0 = time.perf_counter()
        for n in range(int(seconds * HZ)):
            for i in range(ROBOTS):
                pub.put(keys.robot(f"r{i}", "state"), RobotState(robot=f"r{i}", x=float(n), y=float(i), z=0.0,
                                                                  yaw=0.0, place="corridor11",
                                                                  sim_time=time.perf_counter()))
            if n % int(HZ) == 0:
                rss.append((time.perf_counter() - t0, _rss_kib()))
            time.sleep(max(0.0, t0 + (n + 1) / HZ - time.perf_counter()))  # pacing the load, not a wait
        all_in.wait(30)
        base.undeclare()
        for h in reversed(handles):
            h.undeclare()
        reader.join(5)
    half = len(rss) // 2
    first = statistics.fmean(r for _t, r in rss[:half]) if half else float("nan")
    second = statistics.fmean(r for _t, r in rss[half:]) if half else float("nan")
    with lock:
        s, b = _stats(sse.values()), _stats(bus.values())
    return {"robots": ROBOTS, "hz": HZ, "seconds": seconds, "sent": total, "sse": s, "bus": b,
            "p99_over_bus_p99": round(s["p99_ms"] / b["p99_ms"], 2) if b["p99_ms"] else None,
            "lost": total - s["n"], "rss_first_half_kib": round(first), "rss_second_half_kib": round(second),
            "rss_growth_ratio": round(second / first, 3) if half else None}


def report(res: dict[str, Any]) -> str:
    s, b = res["sse"], res["bus"]
    return (f"{res['robots']} robots at {res['hz']:.0f} Hz for {res['seconds']:.0f} s ({res['sent']} states): bus to page "
            f"p50 {s['p50_ms']} ms, p99 {s['p99_ms']} ms (target < 100 ms: x{round(s['p99_ms'] / 100, 2)} of it), max "
            f"{s['max_ms']} ms, {res['lost']} lost; a plain subscriber p50 {b['p50_ms']} ms, p99 {b['p99_ms']} ms: the "
            f"console adds x{res['p99_over_bus_p99']} at p99; resident memory, second half / first half of the run: "
            f"x{res['rss_growth_ratio']} ({res['rss_first_half_kib']} -> {res['rss_second_half_kib']} KiB)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seconds", type=float, default=None,
                    help="how long the robots put their states (default 5 s quick, 300 s full; 1800 for the 30 minutes)")
    args = ap.parse_args()
    print(report(run(quick=args.quick, seconds=args.seconds)))


if __name__ == "__main__":
    main()
