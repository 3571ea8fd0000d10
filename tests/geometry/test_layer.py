"""services/geometry is the bottom layer: it imports numpy, the standard library, schemas and
itself, nothing else of the project."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import services.geometry

ALLOWED_THIRD_PARTY = {"numpy"}


def test_geometry_imports_nothing_above_it():
    root = Path(services.geometry.__file__).parent
    files = sorted(root.glob("*.py"))
    assert {f.stem for f in files} >= {"__init__", "camera", "units", "vertical", "floor"}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    continue  # within services.geometry
                names = [node.module or ""]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                ok = (
                    top in sys.stdlib_module_names
                    or top in ALLOWED_THIRD_PARTY
                    or top == "schemas"
                    or name == "services.geometry"
                    or name.startswith("services.geometry.")
                    or top == "__future__"
                )
                assert ok, f"{f.name} imports {name}"
