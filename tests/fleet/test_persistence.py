"""A restarted `tosmnav dispatcher --store FILE` answers `fleet/tasks` with the tasks of the run
before, and a client id submitted again is still one task (processes on a loopback router)."""

from __future__ import annotations

from pathlib import Path

from schemas import Keys, TaskKind
from schemas.fleet import SubmitReply, SubmitRequest, TaskList, TasksRequest, fleet_key
from services.common.client import request
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import spawn, stop, wait_alive
from tosmnav.commands import SiteProcesses, wait_for_services


def test_a_restarted_dispatcher_keeps_its_tasks(tmp_path: Path) -> None:
    ns = "t_fleet_store"
    keys = Keys(ns)
    ep = f"tcp/127.0.0.1:{free_port()}"
    store = tmp_path / "fleet.sqlite"
    site = SiteProcesses(ep, ["knowledge", "planner"], site="paper", namespace=ns, log_dir=tmp_path / "logs")
    site.start()
    argv = ("dispatcher", "--connect", ep, "--namespace", ns, "--speedup", "0", "--store", str(store))
    task = SubmitRequest(task=TaskKind.GUIDANCE, goal="corridor21", id="order-7")
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_for_services(s, keys, ["knowledge", "planner"], 90.0, site.check_alive)
            outs = []
            first = spawn(*argv)
            try:
                wait_alive(s, keys, "dispatcher", proc=first)
                rep = request(s, fleet_key(ns, "submit"), task, SubmitReply, 30.0)
                other = request(s, fleet_key(ns, "submit"), SubmitRequest(task=TaskKind.GUIDANCE, goal="room311"),
                                SubmitReply, 30.0)
                before = request(s, fleet_key(ns, "tasks"), TasksRequest(), TaskList, 30.0)
            finally:
                outs.append(stop(first))
            second = spawn(*argv)
            try:
                wait_alive(s, keys, "dispatcher", proc=second)
                after = request(s, fleet_key(ns, "tasks"), TasksRequest(), TaskList, 30.0)
                again = request(s, fleet_key(ns, "submit"), task, SubmitReply, 30.0)
                listed = request(s, fleet_key(ns, "tasks"), TasksRequest(), TaskList, 30.0)
            finally:
                outs.append(stop(second))
    finally:
        site.stop()
    for code, out in outs:
        assert code == 0, out[-2000:]
    assert [t.task_id for t in before.tasks] == [rep.task_id, other.task_id]
    assert [(t.task_id, t.request, t.state) for t in after.tasks] == [(t.task_id, t.request, t.state)
                                                                       for t in before.tasks]
    assert after.now >= before.now  # the clock goes on from the stored tasks
    assert again.duplicate and again.task_id == rep.task_id
    assert len(listed.tasks) == 2
