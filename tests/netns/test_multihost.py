"""A site across hosts, in network namespaces: router, knowledge, two planner replicas and two robot
gateways, each in its own namespace, every process started there with `ip netns exec` from the
argv a layout file gives it (tosmnav.deploy.layout). Then the faults of issue 7:

1. a delivery across the site;
2. knowledge killed with -9 during a stream of map updates and restarted with its --store: no
   acknowledged update is lost and the planner carries on;
3. a robot's link down mid-task, then up: the task fails with a reason or carries on, and a task
   sent after the link returns succeeds;
4. the planner replica that answers is killed: the requests go to the other.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from bench.site_procs import has_command
from tests.netns.netns import Net, Proc, netns_available
from tosmnav.deploy.layout import Layout, parse_layout

pytestmark = pytest.mark.slow
HOSTS = ["kb", "pl1", "pl2", "rb1", "rb2"]
LEASE = "transport/link/tx/lease:2000"


def _layout(net: Net, store: Path, gateways: bool) -> Layout:
    procs: list[dict[str, Any]] = [{"name": "router", "host": "router", "service": "router",
                                    "listen": ["tcp/0.0.0.0:7447"]}]
    procs.append({"name": "knowledge", "host": "kb", "service": "knowledge",
                  "connect": [net.router_endpoint("kb")], "args": ["--store", str(store)]})
    for h in ("pl1", "pl2"):
        procs.append({"name": f"planner-{h}", "host": h, "service": "planner", "connect": [net.router_endpoint(h)]})
    if gateways:
        for h, robot in (("rb1", "nrlab04_1"), ("rb2", "kirobot1")):
            procs.append({"name": f"gateway-{h}", "host": h, "service": "gateway", "connect": [net.router_endpoint(h)],
                          "args": ["--robots", robot, "--speedup", "30"]})
    return parse_layout({"defaults": {"mode": "client", "cfg": [LEASE]}, "process": procs})


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Any:
    why = netns_available()
    if why is not None:
        pytest.skip(why)
    gateways = has_command("gateway")
    net = Net(HOSTS)
    store = tmp_path_factory.mktemp("kb") / "store"
    try:
        net.up()
        layout = _layout(net, store, gateways)
        procs: dict[str, Proc] = {}
        for spec in layout.processes:
            host = None if spec.host == "router" else spec.host
            procs[spec.name] = net.run(host, spec.name, "-m", "tosmnav", *spec.argv())
        agent_ep = "tcp/127.0.0.1:7447"  # agents run in the router's namespace: its loopback
        for svc, n in (("knowledge", 1), ("planner", 2), *((("gateway", 2),) if gateways else ())):
            ready = net.run(None, f"ready-{svc}", "-m", "tests.netns.agent", "ready", "--connect", agent_ep,
                            "--service", svc, "--count", str(n), "--timeout", "90")
            ev = ready.expect(lambda e: "ready" in e, 100)
            assert ev["ready"], f"{svc}: {ev}\n" + "\n".join(f"{n}: {p.lines[-4:]}" for n, p in procs.items())
        yield net, layout, procs, agent_ep, gateways
    finally:
        codes = net.close()
        bad = {n: c for n, c in codes.items() if c not in (0, -9)}  # -9: the processes this test killed
        assert not bad, f"processes that did not stop cleanly: {bad}"


def _agent(net: Net, ep: str, name: str, *args: str) -> Proc:
    return net.run(None, name, "-m", "tests.netns.agent", *args, "--connect", ep)


def _task(net: Net, ep: str, robot: str, goal: str, name: str, *extra: str) -> Proc:
    return _agent(net, ep, name, "task", "--robot", robot, "--goal", goal, "--timeout", "240", *extra)  # a loaded machine is slow, not wrong


def test_1_delivery_across_hosts(site: Any) -> None:
    net, _layout, _procs, ep, gateways = site
    if not gateways:
        # stand-ins for robots until a gateway exists: plan clients in the robots' namespaces
        for h in ("rb1", "rb2"):
            p = net.run(h, f"plan-{h}", "-m", "tests.netns.agent", "plans", "--connect", net.router_endpoint(h),
                        "--count", "1")
            assert p.expect(lambda e: "ok" in e, 30)["ok"]
        return
    # two robots on two hosts at once: a delivery (stuff1 waits in corridor11, where nrlab04_1 is)
    a = _task(net, ep, "nrlab04_1", "corridor21", "task-rb1", "--task", "delivery", "--stuff", "stuff1")
    b = _task(net, ep, "kirobot1", "corridor11", "task-rb2")
    behaviors: list[str] = []
    for p in (a, b):
        while True:
            ev = p.expect(lambda e: "event" in e or e.get("accepted") is False, 90)
            if p is a and ev.get("event") == "behavior_done":
                behaviors.append((ev.get("behavior") or ["?"])[0])
            if ev.get("final") is True or ev.get("accepted") is False:
                break
        assert ev.get("outcome") == "succeeded", (ev, p.lines[-30:])
        assert ev.get("place") == ("corridor21" if p is a else "corridor11"), ev
        assert any(e.get("finished") for e in p.collect(30))
    assert behaviors[0] == "get_stuff" and behaviors[-1] == "give_stuff" and len(behaviors) >= 3, behaviors


def test_2_knowledge_kill_9_loses_no_acknowledged_update(site: Any) -> None:
    net, layout, procs, ep, _gw = site
    # long enough that the restarted service (a store to load: seconds on a loaded machine) acks some
    stream = _agent(net, ep, "updates", "updates", "--count", "600", "--period", "0.02")
    for _ in range(30):
        stream.expect(lambda e: "acked" in e, 30)
    procs["knowledge"].kill9()
    spec = layout.get("knowledge")
    procs["knowledge"] = net.run(spec.host, "knowledge-2", "-m", "tosmnav", *spec.argv())
    rest = stream.collect(240)
    assert any("done" in e for e in rest)
    acked = {e["acked"] for e in rest if "acked" in e} | {f"nsbox{i}" for i in range(30)}
    unacked = [e for e in rest if "unacked" in e]
    assert unacked, "the kill came too late to interrupt the stream"
    assert any("acked" in e for e in rest[len(unacked):] + rest), "no update acknowledged after the restart"
    boxes = _agent(net, ep, "boxes", "boxes").expect(lambda e: "boxes" in e, 30)
    assert boxes["ok"]
    lost = sorted(acked - set(boxes["boxes"]))
    assert not lost, f"acknowledged updates lost across kill -9: {lost}"
    plans = _agent(net, ep, "plans-after-kill", "plans", "--count", "3").collect(60)
    assert all(e["ok"] for e in plans if "i" in e), plans


def test_3_robot_link_down_mid_task(site: Any) -> None:
    net, _layout, _procs, ep, gateways = site
    if not gateways:
        p = net.run("rb1", "plan-linkdown", "-m", "tests.netns.agent", "plans", "--connect", net.router_endpoint("rb1"),
                    "--count", "400", "--period", "0.02")
        p.expect(lambda e: e.get("ok") is True, 30)
        net.link("rb1", up=False)
        fail = p.expect(lambda e: e.get("ok") is False, 30)
        net.link("rb1", up=True)
        assert fail["why"] in ("none", "err")
        p.expect(lambda e: e.get("ok") is True, 30)
        return
    t = _task(net, ep, "nrlab04_1", "corridor11", "task-linkdown")
    assert t.expect(lambda e: "accepted" in e, 40)["accepted"]
    t.expect(lambda e: e.get("event") == "behavior_done", 60)
    net.link("rb1", up=False)
    time.sleep(4.0)  # the fault itself: twice the 2 s lease, so both sides declare the link dead
    net.link("rb1", up=True)
    end = t.expect(lambda e: e.get("final") is True or "finished" in e, 240)
    if end.get("outcome") != "succeeded":
        assert end.get("reason") or end.get("finished") is False, end
        again = _task(net, ep, "nrlab04_1", "corridor11", "task-after-link")
        assert again.expect(lambda e: "accepted" in e, 40)["accepted"]
        assert again.expect(lambda e: e.get("final") is True, 90)["outcome"] == "succeeded"


def test_4_planner_replica_killed(site: Any) -> None:
    net, _layout, procs, ep, _gw = site
    p = _agent(net, ep, "plans-failover", "plans", "--count", "60", "--period", "0.03")
    first = p.expect(lambda e: e.get("ok") is True, 30)["replier"]
    zids = {name: _zid(proc) for name, proc in procs.items() if name.startswith("planner-")}
    victim = next((n for n, z in zids.items() if z and (first.startswith(z[:8]) or z.startswith(first[:8]))), None)
    assert victim is not None, (first, zids)
    procs[victim].kill9()
    rest = p.collect(120)
    answered = [e for e in rest if e.get("ok")]
    failed = [e for e in rest if "i" in e and not e.get("ok")]
    other = next(z for n, z in zids.items() if n != victim)
    assert len(failed) <= 1, failed
    assert answered and all(e["replier"].startswith(other[:8]) for e in answered[-20:]), answered[-3:]


def _zid(proc: Proc) -> str:
    import json

    for line in proc.lines:
        if '"msg": "ready"' in line:
            return str(json.loads(line).get("zid", ""))
    return ""
