"""Golden wire files: a change of the wire format shows up here as a reviewed diff.

After an intended change: `python -m tests.contract.samples` and commit the new files.
"""

from __future__ import annotations

import json
from pathlib import Path

import msgpack
import pytest

from schemas import REGISTRY, Message, decode
from schemas.jsonschema import JSON_DIR, render_all
from schemas.keys import Keys
from tests.contract.samples import GOLDEN, SAMPLES


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).TYPE)
def test_golden_bytes(msg: Message) -> None:
    path = GOLDEN / f"{type(msg).TYPE}.msgpack"
    golden = path.read_bytes()
    from schemas import encode

    assert encode(msg) == golden, f"wire format of {type(msg).TYPE} changed; re-record if intended"
    assert decode(golden, type(msg)) == msg


def test_golden_files_are_tagged_maps() -> None:
    for path in GOLDEN.glob("*.msgpack"):
        raw = msgpack.unpackb(path.read_bytes())
        assert raw["_type"] == path.stem and raw["_v"] == REGISTRY[path.stem].VERSION


def test_json_schema_files_are_current() -> None:
    rendered = render_all()
    on_disk = {p.name: p.read_text() for p in JSON_DIR.glob("*.schema.json")}
    assert on_disk == rendered, "schemas/json is stale: run python -m schemas.jsonschema"


def test_samples_validate_against_their_json_schema() -> None:
    jsonschema = pytest.importorskip("jsonschema", reason="the jsonschema package is not installed")
    for msg in SAMPLES:
        schema = json.loads((JSON_DIR / f"{type(msg).TYPE}.schema.json").read_text())
        raw = msgpack.unpackb(GOLDEN.joinpath(f"{type(msg).TYPE}.msgpack").read_bytes())
        raw = {k: (v.decode("latin-1") if isinstance(v, bytes) else v) for k, v in raw.items()}
        jsonschema.validate(raw, schema)


def test_key_table_in_readme_matches_code() -> None:
    readme = (Path(__file__).parents[2] / "schemas" / "README.md").read_text()
    for info in Keys().table():
        row = f"| `{info.key}` | {info.kind} | {info.payload} | {info.encoding} | {info.declared_by} |"
        assert row in readme, f"schemas/README.md lacks the row for {info.key}:\n{row}"


def test_readme_tables_are_current() -> None:
    from schemas.readme import README, render

    text = README.read_text()
    assert render(text) == text, "schemas/README.md tables are stale: run python -m schemas.readme"
