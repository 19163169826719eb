"""Which planner replica owns which robot: rendezvous hashing (services/domain/rendezvous.py, shared
with the knowledge client, which spreads reads over read replicas the same way)."""

from __future__ import annotations

from services.domain.rendezvous import assign, owned_by, owner, weight

__all__ = ["weight", "owner", "assign", "owned_by"]
