"""The parallel-run scheduling hints of tests/conftest.py name tests that exist."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import LONG_SINGLE_TESTS

REPO = Path(__file__).resolve().parents[1]


def test_every_long_single_test_exists():
    """A renamed or removed test left in LONG_SINGLE_TESTS would silently stop being handed out
    first: each entry's file must define its test function (read from the source, without
    importing or collecting it), and a parametrised docs page must exist."""
    for nodeid in LONG_SINGLE_TESTS:
        path, name = nodeid.split("::")
        func, _, param = name.partition("[")
        tree = ast.parse((REPO / path).read_text(encoding="utf-8"))
        names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert func in names, f"{nodeid}: {path} has no function {func}"
        if path == "tests/test_docs_snippets.py":
            page = param.rstrip("]")
            assert (REPO / page).is_file() or (REPO / "docs" / page).is_file(), f"{nodeid}: no page {page}"
