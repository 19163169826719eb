"""The three-host layout (deploy/layouts/three-hosts.toml) in network namespaces: the router and
the primary knowledge service on `server`, a planner replica and a knowledge read replica on each
of `worker1` and `worker2`, and a robot host whose gateway drives two robots. The layout file is
loaded by tosmnav.deploy.layout; only what a namespace network changes is rewritten (plain TCP to
the router's address on each host's link instead of TLS by name, a temporary --store).

1. a delivery across the hosts, and the two planner replicas sharing the robots (each robot's
   `plan/<robot>` answered once, by its rendezvous owner);
2. a knowledge read replica killed with -9 while a client reads through
   `KnowledgeClient(replicas=...)` and writes now and then: its robots' reads go to the survivor
   within the liveliness lease, no read is answered twice, at most the one in flight is lost, no
   read is older than the client's last ack; restarted, it loads the primary's map (at the
   revision of the writes made meanwhile) and serves again;
3. a planner replica killed with -9 while a client asks the shared `plan` key for each robot in
   turn: the survivor serves the victim's robots within the lease, no request is answered twice,
   at most the one in flight is lost; restarted, the replica takes back the robots rendezvous
   hashing gives it (the load re-balances) and the survivor keeps only its own.
"""

from __future__ import annotations

import json
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest

from bench.site_procs import has_command
from services.domain.rendezvous import owner
from tests.netns.netns import Net, Proc, netns_available
from tosmnav.deploy.layout import Layout, ProcessSpec, parse_layout

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "deploy" / "layouts" / "three-hosts.toml"
WORKERS = ["worker1", "worker2"]
HOSTS = [*WORKERS, "robots"]  # `server` is the star's centre: the router's namespace
LEASE_S = 2.0
LEASE = f"transport/link/tx/lease:{int(LEASE_S * 1000)}"
AGENT_EP = "tcp/127.0.0.1:7447"  # agents and the server's processes: the router namespace's loopback
ROBOTS = ("kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1")


def _layout(net: Net, store: Path, gateway: bool) -> Layout:
    data = tomllib.loads(LAYOUT.read_text())
    data["defaults"].pop("config")  # no certificates in the namespaces: plain TCP, no ACL
    data["defaults"]["cfg"] = [LEASE]
    for p in data["process"]:
        p.pop("config", None)
        if p["service"] == "router":
            p["listen"] = ["tcp/0.0.0.0:7447"]
        else:
            p["connect"] = [AGENT_EP if p["host"] == "server" else net.router_endpoint(p["host"])]
        if "--store" in p.get("args", []):
            args = p["args"]
            args[args.index("--store") + 1] = str(store)
    if gateway:
        data["process"].append({"name": "gateway", "host": "robots", "service": "gateway",
                                "connect": [net.router_endpoint("robots")],
                                "args": ["--robots", "nrlab04_1,kirobot1", "--speedup", "30"]})
    return parse_layout(data)


class Site:
    def __init__(self, net: Net, layout: Layout, gateway: bool) -> None:
        self.net, self.layout, self.gateway = net, layout, gateway
        self.procs: dict[str, Proc] = {}

    def start(self, spec: ProcessSpec, name: str | None = None) -> Proc:
        host = None if spec.host == "server" else spec.host
        p = self.net.run(host, name or spec.name, "-m", "tosmnav", *spec.argv())
        self.procs[spec.name] = p
        return p

    def agent(self, name: str, *args: str) -> Proc:
        return self.net.run(None, name, "-m", "tests.netns.agent", *args, "--connect", AGENT_EP)

    def ready(self, service: str, count: int, timeout: float = 120) -> list[str]:
        p = self.agent(f"ready-{service}-{count}", "ready", "--service", service, "--count", str(count),
                       "--timeout", str(timeout))
        ev = p.expect(lambda e: "ready" in e, timeout + 15)
        assert ev["ready"], f"{service}: {ev}\n" + "\n".join(f"{n}: {q.lines[-4:]}" for n, q in self.procs.items())
        return [t.rsplit("/", 1)[-1] for t in ev["tokens"]]


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Any:
    why = netns_available()
    if why is not None:
        pytest.skip(why)
    gateway = has_command("gateway")
    net = Net(HOSTS, subnet="10.232")
    store = tmp_path_factory.mktemp("kb3") / "store"
    try:
        net.up()
        st = Site(net, _layout(net, store, gateway), gateway)
        assert [p.host for p in st.layout.processes[:6]] == ["server", "server", "worker1", "worker1",
                                                             "worker2", "worker2"]
        for spec in st.layout.processes:
            st.start(spec)
            if spec.name == "knowledge":  # replicas wait for a primary, but a loaded machine is slow
                st.ready("knowledge", 1)
        for svc, n in (("planner", 2), ("knowledge-replica", 2), *((("gateway", 1),) if gateway else ())):
            st.ready(svc, n)
        yield st
    finally:
        codes = net.close()
        bad = {n: c for n, c in codes.items() if c not in (0, -9)}  # -9: the processes this test killed
        assert not bad, f"processes that did not stop cleanly: {bad}"


def _zid(proc: Proc) -> str:
    for line in proc.lines:
        if '"msg": "ready"' in line:
            return str(json.loads(line).get("zid", ""))
    return ""


def _instance(proc: Proc) -> str:
    for line in proc.lines:
        if '"msg": "ready"' in line:
            return str(json.loads(line).get("instance", ""))
    return ""


def test_1_delivery_across_hosts_and_planners_share_the_robots(site: Site) -> None:
    planners = {n: p for n, p in site.procs.items() if n.startswith("planner-")}
    zids = {_instance(p): _zid(p) for p in planners.values()}
    asker = site.agent("owners", "owners", "--count", "2")
    got = asker.expect(lambda e: "robots" in e, 120)
    asker.collect(30)
    assert sorted(got["replicas"]) == sorted(zids), (got, zids)
    for robot in ROBOTS:
        r = got["robots"][robot]
        assert r["replies"] == 1 and r["shared_replies"] == 1 and r["shared_ok"] == 1, (robot, r)
        mine = owner(robot, zids)
        assert mine is not None and r["replier"].startswith(zids[mine][:8]), (robot, r, mine, zids)
        assert r["status"].startswith("solved"), r
    if not site.gateway:
        return
    t = site.agent("delivery", "task", "--robot", "nrlab04_1", "--goal", "corridor21", "--task", "delivery",
                   "--stuff", "stuff1", "--timeout", "240")
    behaviors: list[str] = []
    while True:
        ev = t.expect(lambda e: "event" in e or e.get("accepted") is False, 120)
        if ev.get("event") == "behavior_done":
            behaviors.append((ev.get("behavior") or ["?"])[0])
        if ev.get("final") is True or ev.get("accepted") is False:
            break
    assert ev.get("outcome") == "succeeded" and ev.get("place") == "corridor21", (ev, t.lines[-30:])
    assert behaviors[0] == "get_stuff" and behaviors[-1] == "give_stuff", behaviors


def test_2_knowledge_replica_kill_9_reads_go_on(site: Site, tmp_path: Path) -> None:
    replicas = {n: p for n, p in site.procs.items() if n.startswith("knowledge-replica-")}
    by_instance = {_instance(p): n for n, p in replicas.items()}
    enough = tmp_path / "enough"  # the reads go on until the test has seen the restarted replica serve
    reads = site.agent("reads", "reads", "--count", "2", "--duration", "400", "--period", "0.02",
                       "--write-every", "8", "--read-timeout", "4", "--until-file", str(enough))
    assert reads.expect(lambda e: "replicas" in e, 60)["replicas"]
    # the victim: the replica the first replica-served read came from
    first = reads.expect(lambda e: e.get("ok") is True and e.get("instance") != "primary", 60)
    victim = by_instance[first["instance"]]
    survivor = next(i for i, n in by_instance.items() if n != victim)
    for _ in range(20):
        reads.expect(lambda e: e.get("ok") is True, 30)
    replicas[victim].kill9()
    killed_at = time.monotonic()  # the agent's clock is the same machine's monotonic clock
    # the victim's robots are read from the survivor (or the primary) again, within the lease
    victim_robots = _owned(first["instance"], by_instance)
    moved = reads.expect(lambda e: e.get("ok") is True and e.get("robot") in victim_robots
                         and e.get("t", 0) > killed_at and e.get("instance") in (survivor, "primary"), 60)
    assert moved["t"] - killed_at < LEASE_S + 4 + 4, moved  # the lease, one read's timeout, a loaded machine
    for _ in range(30):  # the survivors carry the reads for a while before the victim comes back
        reads.expect(lambda e: e.get("ok") is True, 30)
    spec = site.layout.get(victim)
    again = site.start(spec, f"{victim}-restarted")
    new = str(again.expect(lambda e: e.get("msg") == "ready", 180)["instance"])  # its token is declared
    assert new and new not in by_instance, new
    # the restarted replica serves again: its robots' reads go to it, at the primary's revision
    owned = _owned(new, {new: victim, survivor: "other"})
    if owned:
        served = reads.expect(lambda e: e.get("ok") is True and e.get("instance") == new, 60)
        assert served["revision"] >= served["floor"], served
    status = site.agent("replica-status", "replica", "--instance", new).expect(lambda e: "primary" in e, 60)
    assert status["read"] is not None and status["read"] >= status["primary"], status
    assert status["status"] is not None and status["status"]["revision"] >= status["primary"] > first["floor"], status
    enough.touch()
    reads.collect(60)
    rest = [json.loads(line) for line in reads.lines if line.startswith("{")]  # every line, also those expected
    every = [e for e in rest if "i" in e]
    failed = [e for e in every if not e["ok"]]
    assert any(e.get("done") for e in rest) and len(every) > 50, len(every)  # a loaded machine reads less
    # no read answered twice; no read older than the client's last ack before it
    assert all(n <= 1 for e in every for n in e["replies"]), [e for e in every if any(n > 1 for n in e["replies"])]
    assert all(e["revision"] >= e["floor"] for e in every if e["ok"]), [e for e in every if e["ok"]
                                                                         and e["revision"] < e["floor"]]
    # at most the read in flight at the kill is lost (a dead replica is passed over after it)
    assert len(failed) <= 1 and all(e["tried"] == first["instance"] and e["timeout"] for e in failed), failed
    assert not [e for e in rest if "unacked" in e], "writes go to the primary, which never went down"
    served_after = [e["instance"] for e in every if e["ok"] and e["t"] > killed_at + 0.5]  # a dead one answers nothing
    assert first["instance"] not in served_after and served_after.count(survivor) >= 15, served_after


def _owned(instance: str, live: dict[str, str]) -> set[str]:
    return {r for r in ROBOTS if owner(r, live) == instance}


def _is(zid: str, replier: str) -> bool:
    return bool(replier) and (zid.startswith(replier[:8]) or replier.startswith(zid[:8]))


def test_3_planner_replica_kill_9_robots_move_and_come_back(site: Site, tmp_path: Path) -> None:
    planners = {n: p for n, p in site.procs.items() if n.startswith("planner-")}
    assert len(planners) == 2, sorted(planners)
    ids = {n: (_instance(p), _zid(p)) for n, p in planners.items()}
    # the replica owning the most robots (instance ids hold pids: 1 run in 8 one of two owns none of 4)
    live = {ids[n][0]: n for n in planners}
    victim = max(sorted(planners), key=lambda n: len(_owned(ids[n][0], live)))
    (survivor,) = (n for n in planners if n != victim)
    s_inst, s_zid = ids[survivor]
    v_inst, v_zid = ids[victim]
    enough = tmp_path / "enough-plans"
    asker = site.agent("robotplans", "robotplans", "--duration", "400", "--period", "0.02", "--read-timeout", "10",
                       "--until-file", str(enough))
    # before the kill, each robot's own key is answered by its rendezvous owner

    def by_robot_key(e: dict[str, Any]) -> bool:
        return e.get("ok") is True and e["via"] == "robot"

    for _ in range(2 * len(ROBOTS)):
        e = asker.expect(by_robot_key, 60)
        want = v_zid if owner(e["robot"], {v_inst, s_inst}) == v_inst else s_zid
        assert _is(want, e["replier"]), (e, ids)
    victim_robots = _owned(v_inst, {v_inst: victim, s_inst: survivor})
    assert victim_robots, f"rendezvous gave {victim} no robot of {ROBOTS}: the test needs one"
    planners[victim].kill9()
    killed_at = time.monotonic()
    moved = asker.expect(lambda e: by_robot_key(e) and e["robot"] in victim_robots and e["t"] > killed_at
                         and _is(s_zid, e["replier"]), 90)
    assert moved["t"] - killed_at < LEASE_S + 10 + 4, moved  # the lease, one request's timeout, a loaded machine
    for _ in range(2 * len(ROBOTS)):  # the survivor carries every robot for a while
        e = asker.expect(lambda e: e.get("ok") is True and e["t"] > moved["t"], 60)
        assert _is(s_zid, e["replier"]), e
    again = site.start(site.layout.get(victim), f"{victim}-restarted")
    ready = again.expect(lambda e: e.get("msg") == "ready", 180)
    n_inst, n_zid = str(ready["instance"]), str(ready["zid"])
    assert n_inst and n_inst != v_inst, ready
    back = _owned(n_inst, {n_inst: victim, s_inst: survivor})
    if back:  # the restarted replica takes its robots back: the load re-balances
        served = asker.expect(lambda e: by_robot_key(e) and e["robot"] in back and _is(n_zid, e["replier"]), 90)
        # once it has, each robot's key is answered by its owner among the live replicas
        for _ in range(2 * len(ROBOTS)):
            e = asker.expect(lambda e: by_robot_key(e) and e["t"] > served["t"] + LEASE_S, 60)
            assert _is(n_zid if e["robot"] in back else s_zid, e["replier"]), (e, back)
    enough.touch()
    asker.collect(60)
    every = [json.loads(line) for line in asker.lines if line.startswith("{") and '"i"' in line]
    assert all(n <= 1 for e in every for n in e["replies"]), [e for e in every if max(e["replies"]) > 1]
    failed = [e for e in every if not e["ok"]]
    assert len(failed) <= 1 and all(e["t"] > killed_at for e in failed), failed  # only the one in flight
    assert all(e["status"].startswith("solved") for e in every if e["ok"]), [e for e in every if e["ok"]][-3:]
    after = [e for e in every if e["ok"] and e["t"] > killed_at + 0.5]
    assert not [e for e in after if _is(v_zid, e["replier"])], "a killed replica answered"
