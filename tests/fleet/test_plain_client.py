"""A client with nothing of ours (only zenoh and msgpack) submits a task without a robot to a site
of processes (router, knowledge, planner, gateway with the simulated fleet, dispatcher) and
follows its fleet events to `succeeded`."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tosmnav.commands import SiteProcesses, wait_for_services

CLIENT = '''
import sys
import threading

import msgpack
import zenoh

endpoint, ns = sys.argv[1], sys.argv[2]
conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
conf.insert_json5("scouting/multicast/enabled", "false")
events, done, task = [], threading.Event(), {}


def on_event(sample):
    e = msgpack.unpackb(sample.payload.to_bytes())
    events.append(e)
    if task.get("id") == e["task_id"] and e["final"]:
        done.set()


with zenoh.open(conf) as session:
    sub = session.declare_subscriber(f"{ns}/fleet/events/*", on_event)
    request = {"task": "guidance", "goal": "room111", "id": "plain-client-1"}
    replies = list(session.get(f"{ns}/fleet/submit", payload=msgpack.packb(request), timeout=60.0))
    reply = msgpack.unpackb(replies[0].ok.payload.to_bytes())
    print("reply", reply["task_id"], reply["status"], reply["robot"], flush=True)
    for c in reply["candidates"]:
        print("candidate", c["robot"], c["feasible"], c["finish"], c["obstacle"], file=sys.stderr, flush=True)
    task["id"] = reply["task_id"]
    if any(e["task_id"] == task["id"] and e["final"] for e in list(events)):
        done.set()
    if not done.wait(120.0):
        print("no final event", file=sys.stderr)
        sys.exit(1)
    for e in events:
        if e["task_id"] == task["id"]:
            print("event", e["state"], e["robot"], flush=True)
    sub.undeclare()
'''


def test_client_imports_only_zenoh_and_msgpack() -> None:
    mods = {a.name for n in ast.walk(ast.parse(CLIENT)) if isinstance(n, ast.Import) for a in n.names}
    mods |= {n.module for n in ast.walk(ast.parse(CLIENT)) if isinstance(n, ast.ImportFrom) and n.module}
    assert mods <= {"sys", "threading", "zenoh", "msgpack"}


def test_plain_client_submits_without_a_robot_and_sees_it_succeed(tmp_path: Path) -> None:
    ns = "t_fleet_plain"
    ep = f"tcp/127.0.0.1:{free_port()}"
    services = ["knowledge", "planner", "gateway", "dispatcher"]
    site = SiteProcesses(ep, services, site="paper", namespace=ns, log_dir=tmp_path / "logs",
                         extra_args={"gateway": ["--speedup", "0"], "dispatcher": ["--speedup", "0"]})
    site.start()
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_for_services(s, Keys(ns), services, 90.0, site.check_alive)
        script = tmp_path / "client.py"
        script.write_text(CLIENT, encoding="utf-8")
        out = subprocess.run([sys.executable, str(script), ep, ns], capture_output=True, text=True, timeout=200)
        # the same through the command line: a delivery outdoors (kirobot1 and nrlab02_1 cannot work there)
        cli = subprocess.run([sys.executable, "-m", "tosmnav", "submit", "--task", "delivery", "--goal", "road8",
                              "--stuff", "stuff1", "--connect", ep, "--namespace", ns],
                             capture_output=True, text=True, timeout=200)
        listing = subprocess.run([sys.executable, "-m", "tosmnav", "tasks", "--connect", ep, "--namespace", ns],
                                 capture_output=True, text=True, timeout=60)
    finally:
        codes = site.stop()
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted((tmp_path / "logs").glob("*.log")))
    assert out.returncode == 0, out.stdout + out.stderr + logs
    assert set(codes.values()) == {0}, codes  # every service stopped on SIGINT with exit 0
    lines = out.stdout.splitlines()
    _, task_id, status, robot = lines[0].split()
    assert status in ("assigned", "queued")
    states = [ln.split()[1] for ln in lines[1:]]
    assert states[-1] == "succeeded", out.stdout + logs
    assert "executing" in states
    # the robot that did it is one that can (smartcookie1 cannot work indoors), the quickest of those live
    finals = [ln.split() for ln in lines[1:] if ln.split()[1] == "succeeded"]
    cands = [ln.split()[1:] for ln in out.stderr.splitlines() if ln.startswith("candidate")]
    assert ["smartcookie1", "False", "None", "area"] in cands, out.stderr
    live = {c[0]: float(c[2]) for c in cands if c[1] == "True"}
    assert status == "assigned" and robot == finals[0][2] == min(live, key=lambda r: live[r]), out.stderr
    assert cli.returncode == 0, cli.stdout + cli.stderr + logs
    for r in ("kirobot1", "nrlab02_1"):  # named with its obstacle, planned or bounded out (road8 is off its area)
        assert f"{r:<14} cannot: area road8" in cli.stdout, cli.stdout
    assert cli.stdout.rstrip().splitlines()[-1].split()[4] == "succeeded", cli.stdout
    assert listing.returncode == 0 and "2 tasks" in listing.stdout, listing.stdout + listing.stderr
    assert listing.stdout.count("succeeded") == 2
