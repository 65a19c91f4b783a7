"""The package's layering: no import cycle between its top-level parts (issue 13).

The graph has one node per top-level part of ``grav_design`` (a subpackage such as ``hand`` or
``io``, or a top-level module such as ``grav``, ``names``, ``colors``) and an edge A -> B when
any module of A imports a module of B, at module level or inside a function (a lazy import is
still a dependency). The package's own ``__init__`` is left out: it imports the parts only
lazily, for the top-level verbs (PEP 562), and every part "imports" it implicitly.

Documented exceptions (cycles allowed): none.

Also here: a project import inside a function body says why at the import (``# lazy: ...``), and
the start-up packages ``grav_design.grasp``, ``grav_design.simulate`` and the ``grav_design.serve``
client load none of the heavy libraries (issues 13 and 18).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "grav_design"

#: Cycles between parts that are allowed, as frozensets of part names, with the reason. Empty:
#: there is none today; add one here only with a sentence on why the lazy import is needed.
ALLOWED_CYCLES: dict[frozenset, str] = {}


def import_edges(root: Path = PKG) -> dict[str, dict[str, list[str]]]:
    """{part: {imported part: ["file:line", ...]}} over every import statement of the package
    whose folder is ``root`` (imported as ``grav_design``)."""
    parts = {p.stem for p in root.glob("*.py") if p.stem != "__init__"} | {
        p.name for p in root.iterdir() if p.is_dir() and (p / "__init__.py").exists()
    }
    edges: dict[str, dict[str, list[str]]] = {}
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root).with_suffix("").parts
        if rel == ("__init__",):
            continue  # the package __init__: lazy top-level verbs only
        mod = ["grav_design", *rel]
        pkg = mod[:-1]  # the package a relative import starts from (a package's __init__: itself)
        src_part = rel[0]
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg[: len(pkg) - node.level + 1]
                    m = ".".join(base + ([node.module] if node.module else []))
                else:
                    m = node.module or ""
                targets = [m] + [f"{m}.{a.name}" for a in node.names]  # "from grav_design import hand"
            for t in targets:
                bits = t.split(".")
                if bits[0] != "grav_design" or len(bits) < 2 or bits[1] not in parts or bits[1] == src_part:
                    continue
                edges.setdefault(src_part, {}).setdefault(bits[1], []).append(f"{'/'.join(rel)}.py:{node.lineno}")
    return edges


def cycles(graph: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on, stack, out = set(), [], []
    counter = 0
    nodes = set(graph) | {w for ws in graph.values() for w in ws}
    for start in sorted(nodes):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.add(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    out.append(comp)
    return out


def test_cycle_finder_finds_cycles():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_edge_scan_sees_function_level_and_relative_imports(tmp_path):
    (tmp_path / "hand").mkdir()
    (tmp_path / "io").mkdir()
    (tmp_path / "hand" / "__init__.py").write_text("")
    (tmp_path / "io" / "__init__.py").write_text("")
    (tmp_path / "hand" / "model.py").write_text("def save():\n    from grav_design.io.atomic import w\n")
    (tmp_path / "io" / "export.py").write_text("from ..hand import names\n")
    e = import_edges(tmp_path)
    assert set(e) == {"hand", "io"} and "io" in e["hand"] and "hand" in e["io"]
    assert cycles({a: set(b) for a, b in e.items()}) == [{"hand", "io"}]


def test_no_import_cycle_between_the_parts_of_the_package():
    edges = import_edges()
    graph = {a: set(b) for a, b in edges.items()}
    found = [c for c in cycles(graph) if frozenset(c) not in ALLOWED_CYCLES]
    if found:
        lines = []
        for comp in found:
            for a in sorted(comp):
                for b in sorted(graph.get(a, set()) & comp):
                    lines.append(f"{a} -> {b}: {', '.join(edges[a][b][:3])}")
        pytest.fail("import cycle(s) between parts of grav_design:\n" + "\n".join(lines))


def module_edges(root: Path = PKG) -> dict[str, dict[str, list[str]]]:
    """{module: {imported module: ["file:line", ...]}} between the modules of the package in
    ``root`` (imported as ``grav_design``), module-level and function-body imports alike. A
    ``from pkg import name`` where ``pkg.name`` is a module is an edge to that module; otherwise
    to ``pkg`` (its ``__init__``). The top-level ``grav_design/__init__.py`` is left out (lazy,
    PEP 562)."""
    mods: dict[str, bool] = {}  # module name -> is a package __init__
    for f in root.rglob("*.py"):
        rel = f.relative_to(root).with_suffix("").parts
        name = ".".join(["grav_design", *(rel[:-1] if rel[-1] == "__init__" else rel)])
        mods[name] = rel[-1] == "__init__"
    edges: dict[str, dict[str, list[str]]] = {}
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root).with_suffix("").parts
        if rel == ("__init__",):
            continue
        is_pkg = rel[-1] == "__init__"
        name = ".".join(["grav_design", *(rel[:-1] if is_pkg else rel)])
        base = name.split(".") if is_pkg else name.split(".")[:-1]
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    m = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    m = node.module or ""
                targets = [f"{m}.{a.name}" if f"{m}.{a.name}" in mods else m for a in node.names]
            for t in targets:
                if t in mods and t != name and t != "grav_design":
                    edges.setdefault(name, {}).setdefault(t, []).append(f"{'/'.join(rel)}.py:{node.lineno}")
    return edges


def test_the_module_edge_scan_resolves_submodules_and_packages(tmp_path):
    (tmp_path / "layout").mkdir()
    (tmp_path / "layout" / "__init__.py").write_text("from grav_design.layout.a import f\n")
    (tmp_path / "layout" / "a.py").write_text("def f():\n    from grav_design.layout import b\n")
    (tmp_path / "layout" / "b.py").write_text("from .a import f\nfrom grav_design.layout import f as g\n")
    e = module_edges(tmp_path)
    assert set(e["grav_design.layout.a"]) == {"grav_design.layout.b"}
    assert set(e["grav_design.layout.b"]) == {"grav_design.layout.a", "grav_design.layout"}
    assert cycles({a: set(b) for a, b in e.items()}) == [
        {"grav_design.layout", "grav_design.layout.a", "grav_design.layout.b"}
    ]


def test_no_import_cycle_between_modules():
    """Issue 28: not even two modules of one part import each other (function-body imports
    included); what both need lives in a third module (e.g. ``layout/model.py``)."""
    edges = module_edges()
    graph = {a: set(b) for a, b in edges.items()}
    found = cycles(graph)
    lines = [
        f"{a} -> {b}: {', '.join(edges[a][b][:3])}"
        for comp in found
        for a in sorted(comp)
        for b in sorted(graph[a] & comp)
    ]
    assert not found, "import cycle(s) between modules of grav_design:\n" + "\n".join(lines)


def test_hand_and_io_do_not_depend_on_each_other_both_ways():
    edges = import_edges()
    assert "io" in edges.get("hand", {}), "hand saves specs atomically through io"
    assert "hand" not in edges.get("io", {}), edges.get("io", {}).get("hand")


@pytest.mark.parametrize("leaf, allowed", [("names", set()), ("colors", {"errors", "names"}), ("errors", set())])
def test_leaf_modules_import_only_leaves(leaf, allowed):
    got = set(import_edges().get(leaf, {}))
    assert got <= allowed, f"grav_design.{leaf} imports {sorted(got - allowed)}"


# ------------------------------------------------------------------------- lazy imports say why
#: Parts whose function-body project imports need no ``# lazy:`` comment each, with the reason.
LAZY_EXEMPT = {
    "cli": "every command imports the library inside its body (cli/__init__.py and each module's docstring)",
}


def function_body_project_imports(root: Path = PKG) -> list[tuple[str, int, str]]:
    """(file, line, statement text) of every ``grav_design.*`` / ``solvers.*`` / relative import
    inside a function body under ``root``."""
    found = []
    for f in sorted(root.rglob("*.py")):
        src = f.read_text(encoding="utf-8")
        lines = src.splitlines()
        stack: list[tuple[ast.AST, bool]] = [(ast.parse(src), False)]
        while stack:
            node, in_function = stack.pop()
            for child in ast.iter_child_nodes(node):
                if in_function and isinstance(child, (ast.Import, ast.ImportFrom)):
                    if isinstance(child, ast.Import):
                        names = [a.name for a in child.names]
                    else:
                        names = ["." if child.level else (child.module or "")]
                    if any(n == "." or n.split(".")[0] in ("grav_design", "solvers") for n in names):
                        text = "\n".join(lines[child.lineno - 1 : child.end_lineno])
                        found.append((f.relative_to(root).as_posix(), child.lineno, text))
                inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
                stack.append((child, inner))
    found.sort()
    return found


def test_the_lazy_import_scan_sees_imports_in_functions_and_methods(tmp_path):
    (tmp_path / "m.py").write_text(
        "from grav_design import errors\n"
        "def f():\n    from grav_design.io import atomic\n    import numpy\n"
        "class C:\n    def g(self):\n        from . import x  # lazy: a reason\n"
    )
    got = function_body_project_imports(tmp_path)
    assert [(line, "lazy:" in text) for _, line, text in got] == [(3, False), (7, True)]


def test_function_body_project_imports_say_why():
    """Issue 13: project imports sit at the module top; one stays inside a function only where
    the light-import rule or a start-up path needs it, and then says so at the import
    (``# lazy: numba kernels (issue 18)``, ``# lazy: import cycle a <-> b``, ...)."""
    bare = [
        f"grav_design/{path}:{line}: {text.strip().splitlines()[0]}"
        for path, line, text in function_body_project_imports()
        if "lazy:" not in text and path.split("/")[0] not in LAZY_EXEMPT
    ]
    assert not bare, (
        "project imports inside functions without a '# lazy: <why>' comment (move them to the "
        "module top, or say why they must stay):\n" + "\n".join(bare)
    )


# -------------------------------------------------------------------- heavy libraries stay away
#: Libraries that cost start-up time (issue 18) or are under the light-import rule.
HEAVY = (
    "trimesh",
    "numba",
    "fcl",
    "scipy.spatial",
    "scipy.optimize",
    "networkx",
    "manifold3d",
    "cvxpy",
    "highspy",
    "open3d",
    "plotly",
    "matplotlib",
    "dask",
    "skimage",
)


@pytest.mark.parametrize(
    "module, forbidden",
    [
        ("grav_design.grasp", HEAVY),
        # numba too: the kernels are solvers.kernels.kernel objects, resolved on their first call
        ("grav_design.simulate", HEAVY),
        ("solvers.fastcheck", HEAVY),
        ("grav_design.serve", HEAVY + ("pydantic",)),  # the Client; the server and Session resolve lazily
        # the layout's one compiled loop (farthest-point sampling) is in the AOT module too
        ("grav_design.layout", ("numba", "llvmlite")),
    ],
)
def test_start_up_packages_load_no_heavy_library(module, forbidden):
    code = f"import sys, {module}; print(','.join(h for h in {forbidden!r} if h in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"import {module} loads {out.stdout.strip()}"
