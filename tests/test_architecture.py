"""Import rules: pure cores never import the middleware; msgpack only in the codec; services meet
only through the bus, sharing services/common (middleware helpers) and services/domain (the shared
domain), which import no service; no service imports the CLI."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[1]
ADAPTER_FILES = {"adapter.py", "__main__.py"}
SHARED = {"common", "domain", "viz"}  # packages under services/ that are not services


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
    for svc in (*_services(), "domain"):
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


def _modules(path: Path) -> set[str]:
    """Every absolute module an import statement names (`a.b.c` and `a.b.c.name` for from-imports,
    at any depth, including imports inside functions)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def _services() -> list[str]:
    return sorted(p.name for p in (ROOT / "services").iterdir()
                  if p.is_dir() and (p / "__init__.py").exists() and p.name not in SHARED)


def _service_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "services" else None


def test_the_services_are_found() -> None:
    assert {"knowledge", "planner", "perception", "robot_gateway"} <= set(_services())


def test_no_service_imports_another_service() -> None:
    services = set(_services())
    offenders = []
    for svc in services:
        for path in (ROOT / "services" / svc).rglob("*.py"):
            other = {s for m in _modules(path) if (s := _service_of(m)) in services and s != svc}
            if other:
                offenders.append(f"{path.relative_to(ROOT)} imports {', '.join(sorted(other))}")
    assert not offenders, "services meet over the bus, not by import:\n" + "\n".join(offenders)


def test_no_service_imports_the_cli() -> None:
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "services").rglob("*.py")
                 if any(m == "tosmnav" or m.startswith("tosmnav.") for m in _modules(p))]
    assert not offenders, f"services (and their __main__ modules) must not import the CLI: {offenders}"


def test_shared_packages_import_no_service() -> None:
    services = set(_services())
    offenders = []
    for shared in sorted(SHARED):
        for path in (ROOT / "services" / shared).rglob("*.py"):
            used = {s for m in _modules(path) if (s := _service_of(m)) in services}
            if used:
                offenders.append(f"{path.relative_to(ROOT)} imports {', '.join(sorted(used))}")
    assert not offenders, "services/common, services/domain and services/viz are shared, not services:\n" + "\n".join(offenders)


def test_the_domain_is_pure() -> None:
    offenders = [f"{p.relative_to(ROOT)}: {sorted(bad)}" for p in (ROOT / "services" / "domain").rglob("*.py")
                 if (bad := _imports(p) & {"zenoh", "mcap", "msgpack", "pyoxigraph", "cv2"})]
    offenders += [f"{p.relative_to(ROOT)} imports services.common" for p in (ROOT / "services" / "domain").rglob("*.py")
                  if any(_service_of(m) == "common" for m in _modules(p))]
    assert not offenders, "the domain has no I/O and no middleware:\n" + "\n".join(offenders)
