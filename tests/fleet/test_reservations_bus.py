"""The reservation service on the bus: granted, waiting with why, granted by an event on release,
a bad request answered with an error; and a gateway without it moves alone."""

from __future__ import annotations

import threading
from typing import Any

import pytest

from schemas import Keys, TosmError, decode
from schemas.errors import ErrorCode
from schemas.fleet import (
    ReleaseReply,
    ReleaseRequest,
    ReservationEvent,
    ReserveReply,
    ReserveRequest,
    ReserveStatus,
    ResourcesReply,
    fleet_key,
)
from services.common.client import request, request_bytes
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from services.dispatcher.adapter import dispatcher_setup
from services.dispatcher.config import DispatcherConfig
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.robot_gateway.reservation_client import ReservationClient
from services.robot_gateway.reserve import WaitNote
from tests.conftest import wait_linked, wait_queryable
from tests.gateway.fixtures import paper_turtle


def test_reserve_wait_and_release_over_the_bus(endpoint: str, keys: Keys) -> None:
    ns = keys.namespace
    with open_session(ZenohSettings(mode="peer", listen=(endpoint,))) as ks, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as ds, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as cs:
        wait_linked(ds, ks)
        wait_linked(cs, ks)
        handles: list[Any] = []
        try:
            handles += knowledge_setup(KnowledgeCore(paper_turtle(), site_name="paper"), keys)(ks, "k1")
            handles += dispatcher_setup(keys, DispatcherConfig(speedup=1.0))(ds, "d1")
            events: list[ReservationEvent] = []
            cond = threading.Condition()

            def on(sample: Any) -> None:
                with cond:
                    events.append(decode(bytes(sample.payload.to_bytes()), ReservationEvent))
                    cond.notify_all()

            handles.append(cs.declare_subscriber(fleet_key(ns, "reservations/*"), on))
            wait_queryable(cs, fleet_key(ns, "reserve"))
            body, _e = request_bytes(cs, fleet_key(ns, "resources"), b"", "", 10.0)
            shared = {r.name: r.why for r in decode(body, ResourcesReply).resources}
            assert "elevator2" in shared and "car" in shared["elevator2"]
            key = fleet_key(ns, "reserve")
            a = request(cs, key, ReserveRequest(robot="a", resources=("elevator2",), expected=60.0), ReserveReply, 10.0)
            assert a.status is ReserveStatus.GRANTED
            b = request(cs, key, ReserveRequest(robot="b", resources=("elevator2", "doorway115")), ReserveReply, 10.0)
            assert b.status is ReserveStatus.WAITING and "elevator2 held by a" in b.reason and b.holders
            rel = request(cs, fleet_key(ns, "release"), ReleaseRequest(robot="a"), ReleaseReply, 10.0)
            assert rel.released == ("elevator2",) and rel.granted == ("b",)
            with cond:
                assert cond.wait_for(lambda: any(e.robot == "b" and e.status is ReserveStatus.GRANTED
                                                 for e in events), 10.0)
            assert any(e.robot == "b" and e.status is ReserveStatus.WAITING and "held by a" in e.reason
                       for e in events)
            with pytest.raises(TosmError) as err:
                request(cs, key, ReserveRequest(robot="c", resources=("elevator2",), timeout=-1.0), ReserveReply, 10.0)
            assert err.value.code is ErrorCode.BAD_REQUEST and "timeout" in err.value.message
        finally:
            for h in reversed(handles):
                h.undeclare()


def test_without_a_reservation_service_the_client_says_so_and_grants_nothing(endpoint: str, keys: Keys) -> None:
    with open_session(ZenohSettings(mode="peer", listen=(endpoint,))) as s:
        client = ReservationClient(s, keys, timeout=2.0)
        try:
            assert client.shared() == ()
            notes: list[WaitNote] = []
            g = client.acquire("r", ("elevator2",), expected=10.0, timeout=10.0, task_id="t", on_wait=notes.append,
                               cancelled=threading.Event())
            assert g.status is None and "no reservation service" in g.reason and not notes
        finally:
            client.undeclare()


def test_a_timed_out_ask_brings_the_expected_wait_and_what_is_held(endpoint: str, keys: Keys) -> None:
    """What the executive re-plans with (PlanRequest.waits): the service's last estimate of the wait
    still ahead, and which of the chain's places another robot held."""
    ns = keys.namespace
    with open_session(ZenohSettings(mode="peer", listen=(endpoint,))) as ks, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as ds, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as cs:
        wait_linked(ds, ks)
        wait_linked(cs, ks)
        handles: list[Any] = []
        client = None
        try:
            handles += knowledge_setup(KnowledgeCore(paper_turtle(), site_name="paper"), keys)(ks, "k1")
            handles += dispatcher_setup(keys, DispatcherConfig(speedup=10.0))(ds, "d1")
            wait_queryable(cs, fleet_key(ns, "reserve"))
            client = ReservationClient(cs, keys, timeout=5.0, poll=0.1)
            a = request(cs, fleet_key(ns, "reserve"), ReserveRequest(robot="a", resources=("elevator2",),
                                                                     expected=3600.0), ReserveReply, 10.0)
            assert a.status is ReserveStatus.GRANTED
            notes: list[WaitNote] = []
            g = client.acquire("b", ("elevator2", "doorway115"), expected=60.0, timeout=5.0, task_id="t",
                               on_wait=notes.append, cancelled=threading.Event())
            assert g.status is ReserveStatus.TIMED_OUT and "past its timeout" in g.reason
            assert g.busy == ("elevator2",)  # doorway115 was free: the wait is the car's
            assert 3000.0 < g.expected_wait < 3600.0 and notes and notes[0].expected_wait >= g.expected_wait
        finally:
            if client is not None:
                client.undeclare()
            for h in reversed(handles):
                h.undeclare()
