"""bench_replicas' copy leg: the snapshot pages and the SPARQL pages copy the same triples, and the
figures say how many pages and bytes each took."""

from __future__ import annotations

from bench.bench_replicas import report, snapshot_copy


def test_the_two_copies_have_the_same_triples_and_are_reported() -> None:
    c = snapshot_copy("paper")
    assert c["same_triples"] is True and c["triples"] > 1000 and c["bytes"] > 100_000
    assert c["snapshot_pages"] == 2 and c["sparql_pages"] == 2  # a T-box and an asserted page each, at this size
    assert c["snapshot_s"] > 0 and c["sparql_pages_s"] > 0 and c["sparql_pages_over_snapshot"] is not None
    res = {"alone": {"reads_per_s": 1, "p50_ms": 1, "p99_ms": 1}, "with_replica": {"reads_per_s": 2, "p50_ms": 1,
           "p99_ms": 1}, "clients": 1, "seconds": 1, "cores": [0], "load_average": [0], "replica_over_alone": 2,
           "errors": 0, "snapshot_copies": [c]}
    text = report(res)
    assert f"{c['snapshot_pages']} snapshot pages in {c['snapshot_s']} s" in text and "same triples: True" in text
