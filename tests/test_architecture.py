"""The package's shape, read from its own imports: no circles, and imports flow downward.

Every module of ``gaitopt`` and ``viz`` sits in one layer (the first prefix of :data:`LAYERS` it
matches); an import, at the top of a file or inside a function, may only reach a module in its own
layer or a lower one. Imports between modules of one layer must not form a circle either. Package
``__init__`` files that re-export their own submodules lazily (``gaitopt._compat.lazy_exports``)
name them as strings, which is an import of a lower module, so they pass.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Bottom to top. A module belongs to the first entry with a matching prefix.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("base", ("gaitopt.inputs", "gaitopt.lifetime", "gaitopt.loopback", "gaitopt._compat")),
    ("model", ("gaitopt.model",)),
    ("problem", ("gaitopt.problem",)),
    ("results", ("gaitopt.results",)),
    ("solve", ("gaitopt.solving",)),
    ("store", ("gaitopt.library",)),
    ("styles", ("gaitopt.styles",)),
    ("views", ("viz",)),
    ("sweeps", ("gaitopt.sweeps",)),
    ("studies", ("gaitopt.study", "gaitopt.compare")),
    ("interfaces", ("gaitopt.cli",)),
    ("facade", ("gaitopt",)),
]


def layer_of(module: str) -> int:
    """The layer index of a module, by its longest matching prefix."""
    best = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if module == prefix or module.startswith(prefix + "."):
                length = len(prefix)
                if best is None or length > best[1]:
                    best = (i, length)
    assert best is not None, f"{module} is in no layer of {__file__}: add it"
    return best[0]


def modules() -> dict[str, Path]:
    out = {}
    for package in ("gaitopt", "viz"):
        for path in (ROOT / package).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = path
    return out


def imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the modules of the package it imports (anywhere in the file), by resolving each
    imported name to the longest known module; imports of a package's own parents are skipped
    (they are Python's way to reach the module itself)."""
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*parts, *([base] if base else [])])
                # ``from package import submodule`` imports the submodule, not the package
                targets = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names
                ]
            for target in targets:
                while target and target not in mods:
                    target = target.rpartition(".")[0]
                if target and target != name and not name.startswith(target + "."):
                    graph[name].add(target)
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


GRAPH = imports(modules())


def test_the_graph_reads_the_imports_it_should():
    """A guard against a checker that sees nothing: known arrows are found."""
    assert "gaitopt.model.robot" in GRAPH["gaitopt.solving.solver"]
    assert "gaitopt.results.gait" in GRAPH["gaitopt.library.store"]
    assert "gaitopt.study.create" in GRAPH["gaitopt.cli.study"]
    # a relative import inside a package
    assert "viz.animation" in GRAPH["viz"]


def test_no_import_circles():
    assert circles(GRAPH) == []


def test_imports_flow_downward():
    upward = [
        f"{m} ({LAYERS[layer_of(m)][0]}) imports {t} ({LAYERS[layer_of(t)][0]})"
        for m, targets in GRAPH.items()
        for t in sorted(targets)
        if layer_of(t) > layer_of(m)
    ]
    assert upward == []


def test_argparse_only_in_the_command_line():
    users = [
        m
        for m, path in modules().items()
        if not m.startswith("gaitopt.cli")
        and any(
            isinstance(n, ast.Import | ast.ImportFrom)
            and "argparse"
            in ([a.name for a in n.names] if isinstance(n, ast.Import) else [n.module])
            for n in ast.walk(ast.parse(path.read_text()))
        )
    ]
    assert users == []


def test_the_store_knows_no_solver_stride_or_style():
    store = GRAPH["gaitopt.library.store"] | GRAPH["gaitopt.library.health"]
    assert not {
        t for t in store if t.startswith(("gaitopt.solving", "gaitopt.styles", "gaitopt.sweeps"))
    }
    source = (ROOT / "gaitopt/library/store.py").read_text()
    assert "import casadi" not in source  # reading a library needs no CasADi


def test_domain_code_never_imports_the_command_line():
    below = [m for m in GRAPH if layer_of(m) < layer_of("gaitopt.cli")]
    assert [m for m in below if any(t.startswith("gaitopt.cli") for t in GRAPH[m])] == []


def test_old_module_paths_are_the_moved_modules():
    """Code written before the layers still imports: each old path is the very module at its new
    home (so monkeypatching either patches both), which keeps its own name and spec."""
    import importlib

    from gaitopt._compat import MOVED

    for old, new in MOVED.items():
        module = importlib.import_module(old)
        assert module is importlib.import_module(new), old
        assert module.__name__ == module.__spec__.name == new
    from gaitopt.sweep import Grid, extend_back

    from gaitopt.library import Library, check_file  # a module that became a package
    from gaitopt.problem import GaitProblem

    assert Library.__module__ == "gaitopt.library.store" and check_file.__module__.endswith(
        "health"
    )
    assert GaitProblem.__module__ == "gaitopt.problem.formulation"
    assert Grid.__module__ == "gaitopt.sweeps.grid" and extend_back.__module__.endswith("branches")


def test_the_facade_functions_stay_functions():
    """gaitopt.solve and gaitopt.sweep are functions even once their packages are imported (a
    fresh interpreter: importing the old module path gaitopt.sweep rebinds the name, as the
    module of that name always did)."""
    import subprocess
    import sys

    code = (
        "import gaitopt, gaitopt.solving.solver, gaitopt.sweeps.pipeline\n"
        "assert callable(gaitopt.solve) and callable(gaitopt.sweep)\n"
        "assert gaitopt.sweep.__module__ == 'gaitopt.sweeps.pipeline'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT.parent)
