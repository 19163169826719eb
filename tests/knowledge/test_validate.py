"""Site validation: each class of authoring error is caught with its subject, its line and what to
write instead; every shipped site validates clean."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

from services.knowledge.sites import resolve_site
from services.knowledge.validate import Finding, SiteInvalid, validate_site


@cache
def _minimal() -> str:
    return resolve_site("minimal").turtle


def _line(text: str, needle: str) -> int:
    return next(i + 1 for i, line in enumerate(text.splitlines()) if needle in line)


def _errors(text: str) -> list[Finding]:
    return [f for f in validate_site(text) if f.severity == "error"]


@pytest.mark.parametrize("site", ["paper", "skku", "minimal", "x10"])
def test_every_shipped_site_validates_clean(site: str) -> None:
    assert [str(f) for f in validate_site(resolve_site(site).turtle)] == []


# (what to break: old -> new, the needle of the line the finding must point to, subject, words)
CASES = [
    ("tosm:room11 rdf:type tosm:Office", "tosm:room11 rdf:type tosm:Ofice", "tosm:room11 rdf:type", "room11",
     "unknown class tosm:Ofice; did you mean tosm:Office?"),
    ("    tosm:isConnectedTo tosm:room11 ;", "    tosm:isConectedTo tosm:room11 ;", "tosm:isConectedTo", "doorway11",
     "unknown property tosm:isConectedTo; did you mean tosm:isConnectedTo?"),
    ("    tosm:isConnectedTo tosm:room11 ;", "    tosm:isConnectedTo tosm:room12 ;", "tosm:isConnectedTo tosm:room12",
     "doorway11", "tosm:room12 is referred to but never described (no rdf:type); did you mean tosm:room11?"),
    ('    tosm:velocity "0.5"^^xsd:double ;\n', "", "tosm:robot1 rdf:type", "robot1",
     "a robot needs exactly one tosm:velocity > 0"),
    ('    tosm:footPrintSize "0.6"^^xsd:double ;\n', "", "tosm:robot1 rdf:type", "robot1",
     "a robot needs exactly one tosm:footPrintSize > 0"),
    ('    tosm:velocity "0.5"^^xsd:double ;', "    tosm:velocity 0.5 ;", "tosm:velocity 0.5", "robot1",
     'tosm:velocity of tosm:robot1 is 0.5, a xsd:decimal; the ontology\'s range is xsd:double: write "0.5"^^xsd:double'),
    ('    tosm:assignedTaskAt "10.0"^^xsd:double .', '    tosm:assignedTaskAt "25.0"^^xsd:double .',
     "tosm:assignedTaskAt", "robot1", "tosm:assignedTaskAt is an hour of the day in [0, 24]"),
    ('    tosm:doorState "open" ;', '    tosm:doorState "half-open" ;', "tosm:doorState", "door11",
     'tosm:doorState is one of "open", "closed", "ajar", "unknown"'),
    ('    tosm:entranceSize "1.0"^^xsd:double ;', '    tosm:entranceSize "-1.0"^^xsd:double ;', "tosm:entranceSize",
     "doorway11", "tosm:entranceSize is the doorway's clear width in metres"),
    ('tosm:room11 rdf:type tosm:Office ;\n    tosm:isInsideOf tosm:floor1 ;\n    tosm:isLeafPlace true ;\n'
     '    tosm:floorLevel 1 ;\n    tosm:positionX "5.0"^^xsd:double ;\n    tosm:positionY "7.0"^^xsd:double ;',
     'tosm:room11 rdf:type tosm:Office ;\n    tosm:isInsideOf tosm:floor1 ;\n    tosm:isLeafPlace true ;\n'
     '    tosm:floorLevel 1 ;', "tosm:room11 rdf:type", "room11", "leaf place tosm:room11 has no position"),
    ("    tosm:isConnectedTo tosm:elevator1, tosm:corridor21 ;", "    tosm:isConnectedTo tosm:corridor21 ;",
     "tosm:elevator1 rdf:type", "elevator1", "elevator tosm:elevator1 reaches 1 floor(s)"),
    ("tosm:robot1 rdf:type tosm:DifferentialRobot ;\n    tosm:canWorkingAt tosm:building1 ;",
     "tosm:robot1 rdf:type tosm:DifferentialRobot ;", "tosm:robot1 rdf:type", "robot1",
     "a robot needs tosm:canWorkingAt with at least one place"),
]


@pytest.mark.parametrize(("old", "new", "needle", "subject", "words"), CASES, ids=[c[4][:40] for c in CASES])
def test_each_error_names_subject_line_and_fix(old: str, new: str, needle: str, subject: str, words: str) -> None:
    text = _minimal()
    assert old in text
    broken = text.replace(old, new, 1)
    found = [f for f in _errors(broken) if f.subject == subject and words in f.message]
    assert found, "\n".join(map(str, validate_site(broken)))
    assert found[0].line == _line(broken, needle), found[0]


def test_a_disconnected_place_is_a_warning_with_its_line() -> None:
    broken = _minimal().replace("    tosm:isConnectedTo tosm:elevator1, tosm:corridor21 ;",
                                "    tosm:isConnectedTo tosm:elevator1 ;")
    (w,) = [f for f in validate_site(broken) if f.severity == "warning"]
    assert w.subject == "corridor21" and "no robot can reach it" in w.message
    assert w.line == _line(broken, "tosm:corridor21 rdf:type")


def test_turtle_syntax_errors_give_the_line() -> None:
    broken = _minimal().replace('tosm:material "wood" ;', 'tosm:material "wood ;')
    (f,) = validate_site(broken)
    assert f.subject == "(syntax)" and f.line is not None and f.line >= _line(_minimal(), 'tosm:material "wood"')


def test_a_broken_site_file_is_refused_at_load_with_the_findings(tmp_path: Path) -> None:
    path = tmp_path / "broken.ttl"
    path.write_text(_minimal().replace("tosm:room11 rdf:type tosm:Office", "tosm:room11 rdf:type tosm:Ofice"))
    with pytest.raises(SiteInvalid) as exc:
        resolve_site(str(path))
    assert f"{path}:" in exc.value.message and "did you mean tosm:Office?" in exc.value.message
    ok = tmp_path / "ok.ttl"
    ok.write_text(_minimal())
    assert resolve_site(str(ok)).turtle == _minimal()
