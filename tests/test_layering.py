"""The import graph of the packages: no circle, nothing upward, one module that imports Mitsuba,
the command line on top, no private name borrowed from another package.

Every import counts, function-level ones included, and a package's ``__init__`` importing its
own submodules is an edge like any other (so a submodule importing its package back is a
circle). Read from the source with :mod:`ast`; nothing is imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: Bottom first: each may import only the ones before it.
PACKAGES = ("metric_core", "progressive", "benchmarks")


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path):
    """(imported module, imported names or None, line) for every import in the module."""
    is_package = path.name == "__init__.py"
    here = name if is_package else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = here.split(".")
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            yield base, [a.name for a in node.names], node.lineno


def _edges(name: str, path: Path):
    """(target module of ours, line, names taken) for every import of one of our modules."""
    for base, names, line in _imports(name, path):
        if names is None:
            if base in MODULES:
                yield base, line, ()
            continue
        rest = []
        for n in names:
            if f"{base}.{n}" in MODULES:
                yield f"{base}.{n}", line, ()
            else:
                rest.append(n)
        if rest and base in MODULES:
            yield base, line, tuple(rest)


GRAPH = {
    name: sorted({t for t, _, _ in _edges(name, path) if t != name})
    for name, path in MODULES.items()
}


def _circles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    return out


def _top(module: str) -> str:
    return module.split(".")[0]


def test_the_graph_sees_function_level_imports():
    # progressive.cli builds its parser from its commands inside a function.
    assert "progressive.cli.render" in GRAPH["progressive.cli"]
    assert "metric_core" in GRAPH["progressive.settings._declared"]


def test_no_import_circles():
    assert _circles() == []


def test_nothing_imports_upward():
    order = {p: i for i, p in enumerate(PACKAGES)}
    upward = [
        f"{a} -> {b}"
        for a, targets in GRAPH.items()
        for b in targets
        if order[_top(b)] > order[_top(a)]
    ]
    assert upward == []


def test_the_command_line_is_on_top():
    below = [
        f"{a} -> {b}"
        for a, targets in GRAPH.items()
        for b in targets
        if b.startswith("progressive.cli") and not a.startswith("progressive.cli")
    ]
    assert below == []


def test_only_the_backend_imports_mitsuba():
    found = sorted(
        name
        for name, path in MODULES.items()
        for base, _, _ in _imports(name, path)
        if _top(base) in ("mitsuba", "drjit") and _top(name) != "benchmarks"
    )
    assert found == ["progressive.mitsuba.backend"] * len(found) and found


def _owner(module: str) -> str:
    """The package that owns a module: metric_core, or progressive's first-level subpackage
    (its plain modules belong to ``progressive`` itself)."""
    parts = module.split(".")
    if parts[0] != "progressive" or len(parts) < 2:
        return parts[0]
    return (
        ".".join(parts[:2])
        if ".".join(parts[:2]) in MODULES and MODULES[".".join(parts[:2])].name == "__init__.py"
        else "progressive"
    )


def test_no_private_name_is_borrowed_from_another_package():
    # metric_core and progressive (benchmarks/ has its own check, tests/test_bench_toolkit.py).
    borrowed = []
    for name, path in MODULES.items():
        if _top(name) == "benchmarks":
            continue
        for target, line, names in _edges(name, path):
            if _owner(target) == _owner(name):
                continue
            private = [p for p in target.split(".") if p.startswith("_") and not p.startswith("__")]
            private += [n for n in names if n.startswith("_") and not n.startswith("__")]
            if private:
                borrowed.append(f"{name}:{line} {target} {private}")
    assert borrowed == []
