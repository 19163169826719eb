"""The planner's core modules import no middleware or wire format (ast check)."""

from __future__ import annotations

import ast
from pathlib import Path

import services.planner as pkg

FORBIDDEN = {"zenoh", "msgpack", "mcap"}
NOT_CORE = {"adapter.py", "__main__.py", "handlers.py"}


def test_core_modules_do_not_import_middleware() -> None:
    root = Path(pkg.__file__).parent
    for f in sorted(root.glob("*.py")):
        if f.name in NOT_CORE:
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            for n in names:
                assert n.split(".")[0] not in FORBIDDEN, f"{f.name} imports {n}"
