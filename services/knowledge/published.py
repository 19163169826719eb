"""The state on-demand reads are answered from without the writer's lock: the databases built at
the last committed revision, each with the one before it (the base of a delta). A `Published` is
replaced whole after each commit and build, never changed, so a reader that took it holds one
consistent state while the writer builds the next."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from schemas import OnDemandDatabase, OnDemandDelta
from schemas.ondemand import diff

__all__ = ["Published"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Published:
    revision: int
    dbs: Mapping[str, OnDemandDatabase]  # robot -> its database at `revision`
    bases: Mapping[str, OnDemandDatabase]  # robot -> the one built before (an older revision)

    def built(self, robot: str, db: OnDemandDatabase) -> Published:
        return dataclasses.replace(self, dbs={**self.dbs, robot: db})

    def committed(self, revision: int) -> Published:
        """After a commit: nothing built at `revision` yet; each database held is a base now."""
        return Published(revision=revision, dbs={}, bases={**self.bases, **self.dbs})

    def read(self, robot: str, since: int | None, min_revision: int | None,
             numbered: int | None) -> OnDemandDatabase | OnDemandDelta | None:
        """The robot's database, or the change from `since`; None when this state cannot answer
        (no database built, older than `min_revision`, or not the revision `numbered`)."""
        if (numbered is not None and self.revision != numbered) or (min_revision or 0) > self.revision:
            return None
        db = self.dbs.get(robot)
        if db is None:
            return None
        if since == db.revision:
            return diff(db, db)  # the asker is current: an empty delta
        base = self.bases.get(robot)
        if since is not None and base is not None and base.revision == since:
            return diff(base, db)
        return db
