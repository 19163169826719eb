"""The acks of recent write requests, so that a client retrying a batch whose ack it lost gets the
original ack back instead of the batch applied twice (a new revision) or refused as a conflict.

Each ack is stored in the store's meta graph in the same transaction as the change it reports
(store.py), so after a kill -9 between the commit and the reply the retry still finds it. A
digest of the request's content tells a retry from a different request that reuses an id.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from collections.abc import Iterable

from schemas import ErrorCode, TosmError, UpdateAck

__all__ = ["AckMemory", "digest_of", "REMEMBERED", "MAX_ID"]

REMEMBERED = 1000  # requests whose acks are kept (the most recent ones)
MAX_ID = 200  # characters of a request_id


def digest_of(content: object) -> str:
    """A stable digest of a request's content (a text, or a tuple of frozen dataclasses)."""
    text = content if isinstance(content, str) else repr(content)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:32]


def _json(ack: UpdateAck, digest: str) -> str:
    return json.dumps({"id": ack.request_id, "digest": digest, "revision": ack.revision, "applied": ack.applied,
                       "inferred_added": ack.inferred_added, "inferred_removed": ack.inferred_removed},
                      sort_keys=True, separators=(",", ":"))


class AckMemory:
    def __init__(self, stored: Iterable[str] = (), *, size: int = REMEMBERED) -> None:
        self._size = size
        self._by_id: OrderedDict[str, tuple[UpdateAck, str, str]] = OrderedDict()  # id -> (ack, digest, json)
        for text in sorted(stored, key=lambda t: int(json.loads(t)["revision"])):
            self._add(text)

    def _add(self, text: str) -> None:
        d = json.loads(text)
        ack = UpdateAck(revision=int(d["revision"]), applied=int(d["applied"]), inferred_added=int(d["inferred_added"]),
                        inferred_removed=int(d["inferred_removed"]), request_id=str(d["id"]))
        self._by_id[ack.request_id] = (ack, str(d["digest"]), text)
        self._by_id.move_to_end(ack.request_id)

    @staticmethod
    def check_id(request_id: str) -> None:
        if len(request_id) > MAX_ID:
            raise TosmError(f"request_id of {len(request_id)} characters; the limit is {MAX_ID}", ErrorCode.BAD_REQUEST)

    def recall(self, request_id: str, digest: str) -> UpdateAck | None:
        """The original ack of an applied request with this id and content, None if it is new; a
        different request under a used id is refused (it would be mistaken for a retry)."""
        if not request_id:
            return None
        known = self._by_id.get(request_id)
        if known is None:
            return None
        ack, seen, _ = known
        if seen != digest:
            raise TosmError(f"request_id {request_id!r} was used for a different request (applied at revision "
                            f"{ack.revision}); use a new id for a new request", ErrorCode.BAD_REQUEST)
        return ack

    def plan(self, ack: UpdateAck, digest: str) -> tuple[list[str], list[str]]:
        """The stored acks to add and remove when `ack` is committed (the oldest ones go)."""
        if not ack.request_id:
            return [], []
        add = [_json(ack, digest)]
        over = len(self._by_id) + 1 - self._size
        remove = [text for _a, _d, text in list(self._by_id.values())[:max(over, 0)]]
        return add, remove

    def remember(self, add: list[str], remove: list[str]) -> None:
        """Follow a commit that stored `add` and dropped `remove`."""
        drop = set(remove)
        for rid in [rid for rid, (_a, _d, text) in self._by_id.items() if text in drop]:
            del self._by_id[rid]
        for text in add:
            self._add(text)
