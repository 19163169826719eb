"""Zenoh adapter of the planner service.

Declares `<ns>/planner/plan` and `<ns>/info/planner/<instance>` (queryables), puts
`<ns>/planner/intent/<robot>` (each robot's current behavior sequence, a new revision per plan),
and gets `<ns>/knowledge/ondemand/<robot>` from the knowledge service on every request (the change
since the revision it holds: read-your-writes, see services/common/client.KnowledgeClient).

Replicas share the load by robot (`PlannerReplica`): each declares `<ns>/planner/replica/<instance>`
(liveliness token) and, for each robot it owns, `<ns>/planner/plan/<robot>` (queryable); subscribes to the other replicas' tokens (with history,
so the ones already live are seen at once). Ownership is rendezvous hashing over the live tokens
(services/planner/ownership.py): when a replica joins or its token goes (a clean stop, or a
killed one within the liveliness lease) every replica recomputes it, and each re-declares only
the robots that moved. The robots are those the map knows (asked once the knowledge service
answers, then every `refresh` seconds; a name a request makes up adds no queryable). A joining
replica declares its token only after the robots it will own are declared, so the replicas that
hold them now drop them when their new owner already answers: a robot's key has a queryable all
through a join. Each replica keeps only its own robots' models and databases.

A request on the shared `plan` for a robot owned elsewhere is sent to `plan/<robot>` once (one
hop, `forward_timeout`); when no replica answers there (the owner is gone or not declared yet,
mid-change) or the owner is stopping, this replica serves it itself. Either way the client gets
exactly one reply. Zenoh delivers a query to one complete queryable, so two replicas briefly
declaring the same robot still answer it once.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from schemas import BehaviorSequence, DecodeError, ErrorCode, ErrorReply, Keys, TosmError, decode
from schemas.keys import valid_chunk
from services.common.bus import Handler, Publisher, Reply, Request, serve, serve_info
from services.common.client import KnowledgeClient
from services.common.logs import get_logger, kv

from .core import PlannerCore
from .handlers import PlannerHandlers
from .ownership import owned_by, owner

__all__ = ["planner_setup", "PlannerReplica", "FORWARD_TIMEOUT"]

log = get_logger("planner")

FORWARD_TIMEOUT = 30.0  # seconds an owner may take: longer than any plan, shorter than patience
_ZENOH_TIMEOUT = b"Timeout"


class PlannerReplica:
    """Membership and per-robot queryables of one planner replica; `undeclare()` ends them."""

    def __init__(self, session: Any, keys: Keys, instance: str, serve_owned: Handler, *,
                 robots: Callable[[], tuple[str, ...]] | None = None, service: str = "planner",
                 forward_timeout: float = FORWARD_TIMEOUT, workers: int = 4, refresh: float = 30.0,
                 on_owned: Callable[[frozenset[str]], None] = lambda _o: None) -> None:
        self.session, self.keys, self.instance = session, keys, instance
        self.serve_owned, self.robots_source, self.service = serve_owned, robots, service
        self.forward_timeout, self.refresh = forward_timeout, refresh
        self.on_owned = on_owned
        self._lock = threading.Lock()
        self._members: set[str] = {instance}
        self._robots: set[str] = set()
        self._owned: dict[str, Any] = {}  # robot -> its plan/<robot> queryable
        self._dirty = threading.Event()
        self._stop = threading.Event()
        self._changed = threading.Condition(self._lock)
        self._generation = 0  # bumps each time the declared set is brought up to date
        # owned requests never forward, so this pool always makes progress (forwarders wait on it)
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="plan-owned")
        self._token: Any = None
        self._asked = robots is None  # the map's robots asked once (the token waits for it: `_join`)
        self._sub: Any = None
        self._thread = threading.Thread(target=self._rebalance_loop, name="planner-rebalance", daemon=True)

    # lifecycle -----------------------------------------------------------------------------------
    def start(self) -> PlannerReplica:
        import zenoh

        def on_token(sample: Any) -> None:
            inst = str(sample.key_expr).rsplit("/", 1)[-1]
            with self._lock:
                if sample.kind == zenoh.SampleKind.PUT:
                    self._members.add(inst)
                elif inst != self.instance:
                    self._members.discard(inst)
            self._dirty.set()

        self._sub = self.session.liveliness().declare_subscriber(self.keys.planner_replica("*"), on_token,
                                                                 history=True)
        if self.robots_source is None:  # robots given later (tests, tools): a member from the start
            self._token = self.session.liveliness().declare_token(self.keys.planner_replica(self.instance))
        self._thread.start()
        self._dirty.set()
        return self

    def undeclare(self) -> None:
        """Withdraw the token first (the others take our robots), then our queryables."""
        self._stop.set()
        self._dirty.set()
        with self._lock:
            token, self._token = self._token, None
        for h in (token, self._sub):
            if h is not None:
                h.undeclare()
        self._thread.join(timeout=2.0)
        with self._lock:
            held, self._owned = list(self._owned.values()), {}
        for q in held:
            q.undeclare()
        self._pool.shutdown(wait=False, cancel_futures=True)

    # state ---------------------------------------------------------------------------------------
    def members(self) -> frozenset[str]:
        with self._lock:
            return frozenset(self._members)

    def owned(self) -> frozenset[str]:
        """The robots whose `plan/<robot>` this replica has declared."""
        with self._lock:
            return frozenset(self._owned)

    def wait_settled(self, members: int, timeout: float) -> bool:
        """Until `members` replicas are live and the declared robots follow from them (tests, tools)."""
        with self._changed:
            return self._changed.wait_for(
                lambda: len(self._members) == members and not self._dirty.is_set() and self._in_step(), timeout)

    def _in_step(self) -> bool:
        return frozenset(self._owned) == owned_by(self.instance, self._robots, self._members)

    # forwarding ----------------------------------------------------------------------------------
    def forward(self, robot: str, req: Request) -> Reply | None:
        """The owner's reply to `req`, or None when this replica is to serve it."""
        if not valid_chunk(robot):
            return None  # the core refuses the name with a reason
        with self._lock:
            own = owner(robot, self._members)
            if own is None or own == self.instance or robot in self._owned:
                return None
        return self._ask_owner(robot, req)

    def _ask_owner(self, robot: str, req: Request) -> Reply | None:
        import zenoh

        key = self.keys.plan_robot(robot)
        try:
            for r in self.session.get(key, payload=req.payload or None, encoding=zenoh.Encoding(req.encoding),
                                      timeout=self.forward_timeout):
                if r.ok is not None:
                    return Reply(ok=True, payload=bytes(r.ok.payload.to_bytes()), encoding=str(r.ok.encoding))
                payload = bytes(r.err.payload.to_bytes())
                if payload == _ZENOH_TIMEOUT or _unavailable(payload):
                    log.info("owner did not answer; serving here", extra=kv(robot=robot, key=key))
                    return None
                return Reply(ok=False, payload=payload, encoding=str(r.err.encoding))
        except zenoh.ZError as exc:
            log.warning("forward failed; serving here", extra=kv(robot=robot, error=str(exc)))
        return None  # no queryable on plan/<robot> right now: the owner is gone or not declared yet

    # re-balancing --------------------------------------------------------------------------------
    def _rebalance_loop(self) -> None:
        """Re-balance on each membership change; ask the map's robots until it answers, then every
        `refresh` seconds (robots added to the map at run time get their owner within that)."""
        due = time.monotonic() if self.robots_source is not None else float("inf")
        retry = 0.25  # doubled on each failed ask (knowledge not up yet, or an ACL that denies it)
        while not self._stop.is_set():
            if self.robots_source is not None and time.monotonic() >= due:
                if self._fetch_robots(quiet=retry > 2.0):
                    retry, wait = 0.25, self.refresh
                else:
                    retry = wait = min(retry * 2, self.refresh)
                due = time.monotonic() + wait
            if not self._dirty.wait(max(0.05, min(due - time.monotonic(), 5.0))):
                continue
            self._dirty.clear()
            if self._stop.is_set():
                return
            self._rebalance()

    def _fetch_robots(self, quiet: bool = False) -> bool:
        assert self.robots_source is not None
        try:
            names = self.robots_source()
        except TosmError as exc:  # knowledge not up yet: ask again later
            (log.debug if quiet else log.info)("robots not known yet", extra=kv(error=exc.message))
            return False
        with self._lock:
            new = {n for n in names if valid_chunk(n)} - self._robots
            self._robots |= new
            first, self._asked = not self._asked, True
        if new or first:
            self._dirty.set()
        return True

    def _rebalance(self) -> None:
        with self._lock:
            want = owned_by(self.instance, self._robots, self._members)
            have = set(self._owned)
            drop = [self._owned.pop(r) for r in sorted(have - want)]
            members = len(self._members)
        for q in drop:
            q.undeclare()
        added = {}
        for robot in sorted(want - have):
            added[robot] = serve(self.session, self.keys, self.keys.plan_robot(robot), self.serve_owned,
                                 service=self.service, instance=self.instance, executor=self._pool)
        with self._changed:
            self._owned.update(added)
            self._generation += 1
            self._changed.notify_all()
        if drop or added:
            log.info("re-balanced", extra=kv(instance=self.instance, replicas=members, owned=len(want),
                                             gained=len(added), lost=len(drop)))
        self.on_owned(frozenset(want))
        self._join()

    def _join(self) -> None:
        """Declare the token once the robots this replica will own are declared (the map's robots
        asked, the first re-balance done): the replicas that own them now drop them only when they
        see the token, so a robot's `plan/<robot>` is never without a queryable while one joins."""
        with self._lock:
            if self._token is not None or self._stop.is_set() or not self._asked:
                return
        # declared without the lock: our own token's sample takes it (`on_token`)
        token = self.session.liveliness().declare_token(self.keys.planner_replica(self.instance))
        with self._lock:
            if not self._stop.is_set():
                self._token, token = token, None
        if token is not None:  # stopped meanwhile: never a member
            token.undeclare()


def _unavailable(payload: bytes) -> bool:
    try:
        return decode(payload, ErrorReply).code == ErrorCode.UNAVAILABLE
    except DecodeError:
        return False


class _Pool:
    """A thread pool as a handle the lifecycle undeclares (after the queryable that feeds it)."""

    def __init__(self, name: str, workers: int) -> None:
        self.executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix=name)

    def undeclare(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)


def planner_setup(keys: Keys, service: str = "planner", *, forward_timeout: float = FORWARD_TIMEOUT) -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        pub = Publisher(session)
        source = KnowledgeClient(session, keys)

        def on_intent(key: str, msg: BehaviorSequence) -> None:
            if key:
                pub.put(key, msg)

        core = PlannerCore(ondemand=source, lookup=source.describe)
        handlers = PlannerHandlers(core, keys, on_intent=on_intent)
        replica = PlannerReplica(session, keys, instance, handlers.plan_owned, robots=source.robots,
                                 service=service, forward_timeout=forward_timeout)
        handlers.forward = replica.forward

        def on_owned(robots: frozenset[str]) -> None:  # memory per replica falls as replicas join
            core.retain_models(robots)
            source.retain(robots)

        replica.on_owned = on_owned
        # forwarding waits on another replica: off zenoh's callback threads, apart from owned work
        pool = _Pool("plan-shared", 8)
        out: list[Any] = [pool, serve(session, keys, keys.plan, handlers.plan, service=service, instance=instance,
                                      executor=pool.executor)]
        out.append(serve_info(session, keys, service, instance))
        out.append(replica.start())
        return out

    return setup
