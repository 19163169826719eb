"""The plain-client scripts of docs/clients.md, extracted from the file and run as they are against
an in-process knowledge and planner service on loopback."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from services.knowledge.adapter import knowledge_setup
from services.planner.adapter import planner_setup
from tests.conftest import free_port

DOC = Path(__file__).parents[2] / "docs" / "clients.md"


def scripts() -> dict[str, str]:
    text = DOC.read_text(encoding="utf-8")
    return {m.group(1): m.group(0)[len("```python\n"):-3]
            for m in re.finditer(r"```python\n# file: (\S+)\n.*?```", text, re.S)}


def test_the_doc_has_both_scripts_and_they_import_nothing_of_ours() -> None:
    found = scripts()
    assert set(found) == {"sparql_query.py", "plan_request.py"}
    for name, code in found.items():
        imports = set(re.findall(r"^\s*(?:import|from) (\w+)", code, re.M))
        assert imports <= {"json", "sys", "zenoh", "msgpack"}, (name, imports)


@pytest.fixture(scope="module")
def site(paper_core: Any) -> Any:
    keys = Keys("tosm_clients")
    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_session(ZenohSettings(listen=(ep,))) as svc:
        handles = knowledge_setup(paper_core, keys)(svc, "k1") + planner_setup(keys)(svc, "p1")
        try:
            yield ep, keys
        finally:
            for h in handles:
                h.undeclare()


def _run(tmp_path: Path, name: str, ep: str, ns: str) -> subprocess.CompletedProcess[str]:
    path = tmp_path / name
    path.write_text(scripts()[name], encoding="utf-8")
    return subprocess.run([sys.executable, str(path), ep, ns], capture_output=True, text=True, timeout=120)


def test_sparql_script_prints_working_places_per_robot(site: Any, paper_core: Any, tmp_path: Path) -> None:
    ep, keys = site
    out = _run(tmp_path, "sparql_query.py", ep, keys.namespace)
    assert out.returncode == 0, out.stderr
    rows = dict(line.split() for line in out.stdout.splitlines())
    assert set(rows) == set(paper_core.robots())
    for robot, n in rows.items():  # the same answer as the core's on-demand database gives
        assert int(n) == len(paper_core.ondemand(robot).can_working_at), robot


def test_plan_script_prints_the_guidance_plan(site: Any, paper_core: Any, tmp_path: Path) -> None:
    from schemas import PlanRequest, TaskKind
    from services.planner.core import PlannerCore

    ep, keys = site
    out = _run(tmp_path, "plan_request.py", ep, keys.namespace)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    expected = PlannerCore(ondemand=paper_core.ondemand).plan(
        PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor11", start="corridor32"))
    assert lines[0].startswith(f"{expected.status.value}: {len(expected.behaviors)} behaviors, {expected.duration:.1f} s")
    assert [tuple(x.strip("() ").split()) for x in lines[1:]] == list(expected.behaviors)


def test_script_reports_a_missing_service(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_session(ZenohSettings(listen=(ep,))):
        out = _run(tmp_path, "plan_request.py", ep, "nobody_here")
    assert out.returncode != 0 and "no planner answers on nobody_here/planner/plan" in out.stderr
