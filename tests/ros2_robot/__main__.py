"""`python -m tests.ros2_robot --connect EP [--namespace /kirobot1] [--x X --y Y]`: the stand-in
robot of robot.py as its own process (one JSON line per event on stdout, commands on stdin)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

import zenoh

from .robot import Robot, say, zenoh_config


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.ros2_robot")
    ap.add_argument("--connect", required=True)
    ap.add_argument("--namespace", default="/kirobot1")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--x", type=float, default=0.0)
    ap.add_argument("--y", type=float, default=0.0)
    ap.add_argument("--steps", type=int, default=4)
    a = ap.parse_args()
    conf = zenoh_config(a.connect)
    stop = threading.Event()
    interrupted: list[int] = []  # the handler takes no lock (one that set `stop` could deadlock stop.wait)
    signal.signal(signal.SIGINT, lambda signum, _frame: interrupted.append(signum))
    with zenoh.open(conf) as session:
        robot = Robot(session, a.namespace, a.domain, a.x, a.y, a.steps)
        robot.put_pose()
        robot.put_status()
        say(event="ready", zid=str(session.zid()))

        def commands() -> None:
            for line in sys.stdin:
                cmd = line.strip()
                if cmd == "stall":
                    robot.stall = True
                elif cmd == "silent":
                    robot.silent = True
                elif cmd == "quit":
                    break
                say(event="ok", cmd=cmd)
            stop.set()

        threading.Thread(target=commands, daemon=True).start()
        while not (stop.wait(0.2) or interrupted):  # in slices: a SIGINT may be taken by a zenoh thread
            pass
        robot.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
