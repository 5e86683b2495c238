"""Small modules and short functions: no module of the product, the benchmarks or the studies
over 600 lines, no function over 60 (from its ``def`` line, docstring included)."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 60


def _sources() -> list[Path]:
    roots = [REPO / "src", REPO / "bench", REPO / "studies"]
    return sorted(
        p
        for root in roots
        if root.exists()
        for p in root.rglob("*.py")
        if "/test/" not in str(p) and not p.is_symlink() and ".egg" not in str(p)
    )


def test_sources_are_found():
    names = {p.name for p in _sources()}
    assert {"config.py", "registry.py", "estimator_node.py"} <= names


def test_no_module_over_600_lines():
    long = {str(p.relative_to(REPO)): n for p in _sources()
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}  # fmt: skip
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"


def test_no_function_over_60_lines():
    long = {}
    for p in _sources():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long[f"{p.relative_to(REPO)}:{node.lineno} {node.name}"] = n
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: {long}"
