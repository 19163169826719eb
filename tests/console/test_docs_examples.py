"""docs/console.md's curl and SPARQLWrapper examples, run as written against the test site (only
the console's address is this test's)."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shlex
import shutil
import subprocess
import threading
from typing import Any

import pytest
import rdflib

from schemas import decode
from schemas.fleet import FleetEvent, fleet_events_key
from tests.console.conftest import Site
from tests.ux.docs_commands import ROOT

DOC = (ROOT / "docs" / "console.md").read_text()
DOC_URL = "http://127.0.0.1:8080"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", DOC, flags=re.S | re.M)


def test_the_curl_examples(site: Site) -> None:
    if shutil.which("curl") is None:
        pytest.skip("curl is not installed")
    lines = [ln for b in _blocks("sh") for ln in b.splitlines() if ln.startswith("curl ")]
    assert len(lines) == 4
    finals: dict[str, str] = {}
    ended = threading.Condition()

    def on_event(sample: Any) -> None:
        e = decode(bytes(sample.payload.to_bytes()), FleetEvent)
        if e.final:
            with ended:
                finals[e.task_id] = e.state.value
                ended.notify_all()

    sub = site.session.declare_subscriber(fleet_events_key(site.keys.namespace, "*"), on_event)
    outs = []
    for ln in lines:
        argv = [w.replace(DOC_URL, site.url) for w in shlex.split(ln)]
        done = subprocess.run(argv, capture_output=True, text=True, timeout=180)
        assert done.returncode == 0, (ln, done.stderr)
        outs.append(done.stdout)
    csv, turtle, submitted, tasks = outs
    assert csv.splitlines()[0] == "robot" and len(csv.splitlines()) == 5
    assert len(rdflib.Graph().parse(data=turtle, format="turtle")) >= 4
    rep = json.loads(submitted)
    assert rep["status"] in ("assigned", "queued"), rep
    assert rep["task_id"] in {t["task_id"] for t in json.loads(tasks)["tasks"]}
    try:  # the robot's run ends before the next test reads the map
        with ended:
            assert ended.wait_for(lambda: rep["task_id"] in finals, 180), "the documented task did not end"
        assert finals[rep["task_id"]] == "succeeded", finals
    finally:
        sub.undeclare()


def test_the_sparqlwrapper_example(site: Site) -> None:
    (code,) = _blocks("python")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code.replace(DOC_URL, site.url), "docs/console.md", "exec"), {})  # noqa: S102
    rows = [ln.split() for ln in out.getvalue().splitlines()]
    assert {r[0].rsplit("#", 1)[1] for r in rows} == {"kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1"}
