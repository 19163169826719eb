"""`tosmnav replay --check`: feed a recording's requests to fresh pure cores, compare the replies.

The knowledge core is rebuilt from the site the recorded knowledge service announced (its
ServiceInfo reply; a recording that starts after the map changed, revision > 0, is refused with the
reason rather than reported as differences), every recorded request is handled again in the order the services answered
them, and each reply must equal the recorded one exactly — except the fields a message type
declares volatile (wall-clock timings), which are masked.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from schemas import REGISTRY, DecodeError, Keys, QueryTap, ReplyTap, ServiceInfo, decode
from schemas.codec import unpack
from services.common.bus import Reply, Request, call
from services.common.replay import read_metadata, read_recording

__all__ = ["Difference", "CheckResult", "check_recording", "keymatch"]


@dataclasses.dataclass(frozen=True)
class Difference:
    key: str
    qid: str
    detail: str

    def __str__(self) -> str:
        return f"{self.key} (query {self.qid}): {self.detail}"


@dataclasses.dataclass(frozen=True)
class CheckResult:
    checked: int
    differences: tuple[Difference, ...]
    skipped: tuple[str, ...] = ()
    refused: str = ""  # why the recording cannot be checked at all (not a difference: nothing was compared)

    @property
    def ok(self) -> bool:
        return not self.refused and not self.differences and self.checked > 0


def keymatch(pattern: str, key: str) -> bool:
    """Zenoh-style match of a concrete key against a pattern with `*` chunks and a final `**`."""
    p, k = pattern.split("/"), key.split("/")
    if p and p[-1] == "**":
        return len(k) >= len(p) - 1 and all(a == "*" or a == b for a, b in zip(p[:-1], k, strict=False))
    return len(p) == len(k) and all(a == "*" or a == b for a, b in zip(p, k, strict=True))


def _plain(data: bytes, encoding: str) -> Any:
    mime = encoding.partition(";")[0]
    if mime == "application/msgpack":
        value = unpack(data)
        if isinstance(value, dict) and isinstance(value.get("_type"), str):
            cls = REGISTRY.get(value["_type"])
            if cls is not None:
                for f in cls.VOLATILE:
                    if f in value:
                        value[f] = "<volatile>"
        return value
    if "json" in mime:
        return json.loads(data)
    if mime == "application/n-triples":  # a graph is a set: the order of its lines is the store's, not ours
        return sorted(line for line in data.decode("utf-8").splitlines() if line.strip())
    return data


def _diff(a: Any, b: Any, path: str = "$") -> str | None:
    if type(a) is not type(b) and not (isinstance(a, int | float) and isinstance(b, int | float)):
        return f"{path}: recorded {a!r:.200} but replay gave {b!r:.200}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b), key=str):
            if k not in a:
                return f"{path}.{k}: absent in the recording, replay gave {b[k]!r:.200}"
            if k not in b:
                return f"{path}.{k}: recorded {a[k]!r:.200}, absent in replay"
            d = _diff(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            d = _diff(x, y, f"{path}[{i}]")
            if d:
                return d
        if len(a) != len(b):
            return f"{path}: recorded {len(a)} items, replay gave {len(b)}"
        return None
    return None if a == b else f"{path}: recorded {a!r:.200} but replay gave {b!r:.200}"


def compare(recorded: Reply, replayed: Reply, *, unordered: bool = False) -> str | None:
    """None if the replies agree; `unordered`: the rows of SPARQL JSON results are a multiset (a
    query without ORDER BY: the row order is the store's, which differs between copies of it)."""
    if recorded.ok != replayed.ok:
        return (f"recorded {'a reply' if recorded.ok else 'an error'}, replay gave "
                f"{'a reply' if replayed.ok else 'an error'}: {replayed.payload[:200]!r}")
    if recorded.encoding != replayed.encoding:
        return f"encoding: recorded {recorded.encoding!r}, replay gave {replayed.encoding!r}"
    try:
        a, b = _plain(recorded.payload, recorded.encoding), _plain(replayed.payload, replayed.encoding)
        if unordered:
            a, b = _rows_sorted(a), _rows_sorted(b)
        return _diff(a, b)
    except (DecodeError, ValueError) as exc:
        return None if recorded.payload == replayed.payload else f"payloads differ and do not decode: {exc}"


def _rows_sorted(value: Any) -> Any:
    rows = value.get("results", {}).get("bindings") if isinstance(value, dict) else None
    if isinstance(rows, list):
        value = {**value, "results": {**value["results"], "bindings": sorted(rows, key=lambda r: json.dumps(
            r, sort_keys=True))}}
    return value


def _unordered(q: QueryTap, keys: Keys) -> bool:
    """A SPARQL query whose rows come in no defined order (no ORDER BY anywhere in its text)."""
    return q.key == keys.sparql and re.search(rb"\bORDER\s+BY\b", q.payload, re.IGNORECASE) is None


def _stopped(rep: ReplyTap) -> bool:
    from schemas import ErrorCode, ErrorReply

    if rep.ok:
        return False
    try:
        return decode(rep.payload, ErrorReply).code in (ErrorCode.TIMEOUT, ErrorCode.UNAVAILABLE)
    except DecodeError:
        return False


OnDemandFn = Callable[..., Any]


def _routes(keys: Keys, site: str, planner_ondemand: Callable[[Any], OnDemandFn]
            ) -> dict[str, Callable[[Request], Reply]]:
    """Handlers of fresh cores: a knowledge core rebuilt from the site, and a planner whose
    on-demand databases are the ones the recorded planner used (`planner_ondemand(core)`)."""
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.handlers import KnowledgeHandlers
    from services.knowledge.sites import resolve_site

    resolved = resolve_site(site)
    core = KnowledgeCore(resolved.turtle, site_name=site)
    routes = dict(KnowledgeHandlers(core, keys).routes())
    try:
        from services.planner.core import PlannerCore
        from services.planner.handlers import PlannerHandlers
    except ImportError:
        return routes
    routes.update(PlannerHandlers(PlannerCore(ondemand=planner_ondemand(core), lookup=core.describe),
                                 keys).routes())
    return routes


def _in_handling_order(replies: list[ReplyTap], service: str) -> list[ReplyTap]:
    """The replies in recording order, except that a serialising service's replies follow its own
    handling sequence (its taps may cross on the way to the recorder)."""
    slots = [i for i, r in enumerate(replies) if r.service == service and r.seq > 0]
    ordered = sorted((replies[i] for i in slots), key=lambda r: r.seq)
    out = list(replies)
    for i, r in zip(slots, ordered, strict=True):
        out[i] = r
    return out


def check_recording(path: Path | str, *, routes_factory: Callable[..., dict[str, Callable[[Request], Reply]]]
                    = _routes) -> CheckResult:
    from schemas import OnDemandDatabase, OnDemandDelta, PlanReply, decode_any
    from schemas.ondemand import patch

    meta = read_metadata(path)
    keys = Keys(meta.get("namespace", "tosm"))
    queries: dict[tuple[str, str], QueryTap] = {}
    replies: list[ReplyTap] = []
    for r in read_recording(path):
        if r.topic.startswith(f"{keys.namespace}/_tap/query/"):
            tap = decode(r.data, QueryTap)
            queries[(tap.service, tap.qid)] = tap
        elif r.topic.startswith(f"{keys.namespace}/_tap/reply/"):
            replies.append(decode(r.data, ReplyTap))
    replies = _in_handling_order(replies, "knowledge")
    info_prefix = f"{keys.namespace}/info/"
    site = ""
    for rep in replies:
        if rep.key.startswith(info_prefix + "knowledge/") and rep.ok:
            si = decode(rep.payload, ServiceInfo)
            if si.revision != 0:
                return CheckResult(0, (), refused=(
                    f"the recording starts mid-session, at knowledge revision {si.revision} of site {si.site!r}: "
                    "the map's earlier changes are not in it, so fresh cores cannot reproduce its replies. "
                    "Start the recorder before the site's first map update (tosmnav record right after "
                    "tosmnav up), or replay it without --check"))
            site = si.site
            break
    if not site:
        return CheckResult(0, (), refused=(
            "the recording holds no knowledge ServiceInfo (which site, which revision), so there is nothing "
            "to rebuild the cores from: record with tosmnav record, which asks every service for it"))
    # the databases the recorded knowledge service handed out (each is itself checked below), so that the
    # planner is replayed on exactly the database it planned with, cached or not
    dbs: dict[tuple[str, int], OnDemandDatabase] = {}
    od_prefix = keys.ondemand("")
    for rep in replies:
        if rep.ok and rep.key.startswith(od_prefix):
            msg = decode_any(rep.payload)
            if isinstance(msg, OnDemandDelta):  # from a database handed out before, in handling order
                base = dbs.get((msg.robot, msg.base_revision))
                if base is not None:
                    dbs[(msg.robot, msg.revision)] = patch(base, msg)
            elif isinstance(msg, OnDemandDatabase):
                dbs[(msg.robot, msg.revision)] = msg
    expected_revision: dict[str, int] = {}

    def planner_ondemand(core: Any) -> OnDemandFn:
        def get(robot: str, assigned_at: float | None = None, min_revision: int | None = None) -> Any:
            rev = expected_revision.get("rev")
            db = dbs.get((robot, rev)) if rev is not None else None
            return db if db is not None else core.ondemand(robot, assigned_at, min_revision)

        return get

    routes = routes_factory(keys, site, planner_ondemand)
    first_qid = _first_qids(queries.values())
    diffs: list[Difference] = []
    skipped: list[str] = []
    checked = 0
    for rep in replies:
        if rep.key.startswith(info_prefix):
            continue
        asked = queries.get((rep.service, rep.qid))
        if asked is None:
            if _asked_before_recording(rep.qid, first_qid):
                skipped.append(rep.key)  # a read in flight when the recorder attached: nothing to check it with
            else:
                diffs.append(Difference(rep.key, rep.qid, "reply without its query in the recording"))
            continue
        handler = next((h for pat, h in routes.items() if keymatch(pat, rep.key) or pat == rep.key), None)
        if handler is None:
            skipped.append(rep.key)
            continue
        if _stopped(rep):  # a query stopped at its time limit, or whose reader died: the machine's doing,
            skipped.append(f"{rep.key} (stopped when recorded)")  # and replaying it here has no limit
            continue
        expected_revision.clear()
        if rep.ok and (rep.key == keys.plan or rep.key.startswith(keys.plan + "/")):  # plan or plan/<robot>
            try:
                expected_revision["rev"] = decode(rep.payload, PlanReply).revision
            except DecodeError:
                pass
        got = call(handler, Request(key=asked.key, payload=asked.payload, encoding=asked.encoding,
                                    parameters=asked.parameters))
        checked += 1
        d = compare(Reply(ok=rep.ok, payload=rep.payload, encoding=rep.encoding), got, unordered=_unordered(asked, keys))
        if d:
            diffs.append(Difference(rep.key, rep.qid, d))
    return CheckResult(checked, tuple(diffs), tuple(sorted(set(skipped))))


def _qid_parts(qid: str) -> tuple[str, int] | None:
    """(process instance, sequence number) of a qid `<instance>-<n>`; None for another form."""
    instance, _, n = qid.rpartition("-")
    return (instance, int(n)) if instance and n.isdigit() else None


def _first_qids(taps: Iterable[QueryTap]) -> dict[str, int]:
    """The first recorded query number of each process: its queries are numbered in arrival order."""
    first: dict[str, int] = {}
    for tap in taps:
        parts = _qid_parts(tap.qid)
        if parts is not None and parts[1] < first.get(parts[0], 1 << 62):
            first[parts[0]] = parts[1]
    return first


def _asked_before_recording(qid: str, first: dict[str, int]) -> bool:
    """A reply whose query the process numbered before the first one the recording holds was asked
    before the recorder attached (and answered after): not a lost query. A later number is one the
    recording lost."""
    parts = _qid_parts(qid)
    return parts is not None and parts[0] in first and parts[1] < first[parts[0]]
