"""Import rules: pure cores never import the middleware; msgpack only in the codec."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[1]
ADAPTER_FILES = {"adapter.py", "__main__.py"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def test_cores_do_not_import_zenoh_or_mcap() -> None:
    offenders = []
    for svc in ("knowledge", "planner", "perception", "robot_gateway", "dispatcher"):
        for path in (ROOT / "services" / svc).rglob("*.py"):
            if path.name in ADAPTER_FILES:
                continue
            bad = _imports(path) & {"zenoh", "mcap"}
            if bad:
                offenders.append(f"{path.relative_to(ROOT)} imports {', '.join(sorted(bad))}")
    assert not offenders, "pure cores must not import the middleware:\n" + "\n".join(offenders)


def test_msgpack_only_in_the_codec() -> None:
    offenders = [str(p.relative_to(ROOT)) for base in ("services", "schemas", "tosmnav")
                 for p in (ROOT / base).rglob("*.py") if "msgpack" in _imports(p) and p.name != "codec.py"]
    assert not offenders, f"msgpack is imported outside schemas/codec.py: {offenders}"


def test_schemas_are_pure() -> None:
    for path in (ROOT / "schemas").rglob("*.py"):
        assert not _imports(path) & {"zenoh", "mcap", "pyoxigraph"}, path
