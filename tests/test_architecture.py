"""The package structure: no import cycle, the layers depend one way, importing changes nothing.

The import graph is read from the source with :mod:`ast` (every ``import`` statement, those
inside functions included: a cycle closed by a deferred import still means the two modules
cannot be understood, or loaded, one before the other).  Imports under ``if TYPE_CHECKING:``
are left out: they never run.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("jtongue", "fitting", "data_synthetic")
#: jtongue's private top-level helpers: every layer may use them.
HELPERS = frozenset({"jtongue._errors", "jtongue._io", "jtongue._padding", "jtongue._config",
                     "jtongue._export"})


@dataclass(frozen=True)
class Import:
    """One dependency: ``source`` runs ``target``'s code, at ``path:line``."""

    source: str
    target: str
    path: str
    line: int


def _module_files() -> dict[str, Path]:
    """Module name -> file for every module of the three packages (a package is its
    ``__init__.py``)."""
    files = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            files[".".join(parts)] = path
    return files


MODULES = _module_files()


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_nodes(tree: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement of ``tree``, at any depth, except under ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)  # the ``else:`` branch does run
            continue
        stack.extend(ast.iter_child_nodes(node))


def _prefixes(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def _imports_of(module: str, path: Path, source: str | None = None) -> list[Import]:
    """The project modules whose code ``module`` (file ``path``, text ``source``: default the
    file's) runs through its import statements.

    ``import a.b.c`` and ``from a.b import c`` (``c`` a module) depend on ``a.b.c``; ``from
    a.b import name`` (not a module) depends on the package ``a.b``.  Importing a module also
    runs every parent package's ``__init__``: those edges are added too, except to the
    packages that contain ``module`` itself (they are already being imported when it runs,
    so a package's ``__init__`` importing its own children is not a cycle).
    """
    is_package = path.name == "__init__.py"
    own_package = module if is_package else module.rpartition(".")[0]
    ancestors = set(_prefixes(module))
    rel = path.relative_to(ROOT).as_posix()
    source = path.read_text() if source is None else source
    found: list[Import] = []

    def add(target: str, line: int) -> None:
        for parent in _prefixes(target)[:-1]:
            if parent in MODULES and parent not in ancestors:
                found.append(Import(module, parent, rel, line))
        if target in MODULES and target != module:
            found.append(Import(module, target, rel, line))

    tree = ast.parse(source, filename=str(path))
    for node in sorted(_import_nodes(tree), key=lambda n: (n.lineno, n.col_offset)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node.lineno)
            continue
        if node.level:
            base_parts = own_package.split(".")
            if node.level > 1:
                base_parts = base_parts[: -(node.level - 1)]
            base = ".".join(base_parts + ([node.module] if node.module else []))
        else:
            base = node.module or ""
        for alias in node.names:
            child = f"{base}.{alias.name}"
            add(child if child in MODULES else base, node.lineno)
    return found


IMPORTS = [imp for name, path in MODULES.items() for imp in _imports_of(name, path)]


def _graph(imports: list[Import]) -> dict[str, dict[str, Import]]:
    graph: dict[str, dict[str, Import]] = {name: {} for name in MODULES}
    for imp in imports:
        graph[imp.source].setdefault(imp.target, imp)  # the first statement names the edge
    return graph


def _strongly_connected(graph: dict[str, dict[str, Import]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one module (iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                members = []
                while True:
                    top = stack.pop()
                    on_stack.discard(top)
                    members.append(top)
                    if top == node:
                        break
                if len(members) > 1:
                    components.append(sorted(members))
    return sorted(components)


def _cycle_in(component: list[str], graph: dict[str, dict[str, Import]]) -> list[Import]:
    """One cycle through the first module of ``component``, as the imports that close it."""
    members = set(component)
    start = component[0]
    # Breadth-first from start inside the component back to start: the shortest cycle.
    previous: dict[str, Import] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for target, imp in sorted(graph[node].items()):
                if target not in members:
                    continue
                if target == start:
                    cycle = [imp]
                    while cycle[0].source != start:
                        cycle.insert(0, previous[cycle[0].source])
                    return cycle
                if target not in previous:
                    previous[target] = imp
                    following.append(target)
        frontier = following
    raise AssertionError(f"{component} is not strongly connected")  # pragma: no cover


def _describe(cycle: list[Import]) -> str:
    steps = " -> ".join(f"{imp.source} ({imp.path}:{imp.line})" for imp in cycle)
    return f"{steps} -> {cycle[0].source}"


def _report(component: list[str], graph: dict[str, dict[str, Import]]) -> str:
    """The modules of a cycle, one shortest cycle through them and every import inside."""
    inside = [imp for m in component for t, imp in sorted(graph[m].items()) if t in component]
    lines = [f"cycle among {', '.join(component)}: {_describe(_cycle_in(component, graph))}"]
    lines += [f"    {i.source} imports {i.target} ({i.path}:{i.line})" for i in inside]
    return "\n".join(lines)


def test_the_graph_has_every_module_and_the_package_structure():
    assert len(MODULES) > 60 and {"jtongue", "fitting", "data_synthetic"} <= set(MODULES)
    edges = {(i.source, i.target) for i in IMPORTS}
    assert ("jtongue", "jtongue.model") in edges
    assert ("jtongue.tessellate", "jtongue.tessellate._mesh") in edges
    # a package's __init__ importing its children is no edge to itself or to its parents
    assert not [(a, b) for a, b in edges if a == b]
    assert ("jtongue.tessellate", "jtongue") not in edges


_SAMPLE = """
from typing import TYPE_CHECKING
import jtongue.model._field
from .. import presets
from ..geometry import Palate
from . import _lipsync
if TYPE_CHECKING:
    from ..speech import Timeline
else:
    from ..tessellate import Mesh
def later():
    import fitting
    from jtongue.render import draw_3d
"""


def test_each_kind_of_import_statement_becomes_its_edges():
    path = ROOT / "jtongue" / "animation" / "_sample.py"
    edges = [(i.target, i.line) for i in _imports_of("jtongue.animation._sample", path, _SAMPLE)]
    assert edges == [
        ("jtongue.model", 3), ("jtongue.model._field", 3),  # the parent package runs first
        ("jtongue.presets", 4),  # ``from package import module``: the module
        ("jtongue.geometry", 5),  # ``from package import name``: the package
        ("jtongue.animation._lipsync", 6),  # no edge to its own package or to jtongue
        ("jtongue.tessellate", 10),  # the ``else:`` of TYPE_CHECKING runs, its body not
        ("fitting", 12), ("jtongue.render", 13),  # inside a function
    ], edges


def test_cycle_finder_reports_a_planted_cycle():
    a = Import("p.a", "p.b", "p/a.py", 3)
    b = Import("p.b", "p.c", "p/b.py", 4)
    c = Import("p.c", "p.a", "p/c.py", 5)
    graph = {"p.a": {"p.b": a}, "p.b": {"p.c": b}, "p.c": {"p.a": c}, "p.d": {"p.a": a}}
    (component,) = _strongly_connected(graph)
    assert component == ["p.a", "p.b", "p.c"]
    assert _describe(_cycle_in(component, graph)) == (
        "p.a (p/a.py:3) -> p.b (p/b.py:4) -> p.c (p/c.py:5) -> p.a")
    assert _strongly_connected({"p.a": {"p.b": a}, "p.b": {}}) == []


def test_there_is_no_import_cycle():
    graph = _graph(IMPORTS)
    cycles = [_report(c, graph) for c in _strongly_connected(graph)]
    assert cycles == [], "import cycles:\n" + "\n".join(cycles)


def _layer(module: str) -> str:
    """The unit the layering rules speak of: a jtongue subpackage (``geometry._palate`` on
    its own), a helper module, the root ``jtongue``, or the package ``fitting`` /
    ``data_synthetic``."""
    parts = module.split(".")
    if parts[0] != "jtongue":
        return parts[0]
    if module == "jtongue.geometry._palate":
        return "geometry._palate"
    return ".".join(parts[:2]) if len(parts) > 1 else "jtongue"


#: jtongue's layers (see docs/architecture.md): the jtongue subpackages each may import,
#: besides its own modules and the private helpers.  ``jtongue`` itself (the root package,
#: which imports model, geometry and tessellate) is no dependency of any layer.
ALLOWED = {
    "jtongue.model": set(),
    "geometry._palate": {"jtongue.model"},
    "jtongue.tessellate": {"jtongue.model"},
    "jtongue.geometry": {"jtongue.model", "jtongue.tessellate", "geometry._palate"},
    "jtongue.render": {"jtongue.model", "jtongue.tessellate", "jtongue.geometry",
                       "geometry._palate"},
    "jtongue.speech": set(),
}
#: A speaker (anatomy, poses, palate, constrictions) builds on the model's geometry; the
#: presets are one speaker.
ALLOWED["jtongue.speaker"] = {"jtongue.model", "jtongue.tessellate", "jtongue.geometry",
                              "geometry._palate"}
ALLOWED["jtongue.presets"] = ALLOWED["jtongue.speaker"] | {"jtongue.speaker"}
ALLOWED["jtongue.coarticulation"] = (
    ALLOWED["jtongue.render"] | {"jtongue.render", "jtongue.speech", "jtongue.presets",
                                 "jtongue.speaker"})
ALLOWED["jtongue.animation"] = ALLOWED["jtongue.coarticulation"] | {"jtongue.coarticulation"}
ALLOWED["jtongue.edit"] = ALLOWED["jtongue.coarticulation"] | {"jtongue.coarticulation"}
#: Acoustics (area function, tube, synthesis) reads a shape, its palate and its speaker.
ALLOWED["jtongue.acoustics"] = ALLOWED["jtongue.speaker"] | {"jtongue.speaker"}


for _helper in HELPERS:
    ALLOWED[_helper] = set()  # the helpers use only each other


def _layer_violations(imports: list[Import]) -> list[str]:
    """One line per import that breaks the dependency direction."""
    bad = []
    for imp in imports:
        src, dst = _layer(imp.source), _layer(imp.target)
        where = f"{imp.source} imports {imp.target} ({imp.path}:{imp.line})"
        if (src.startswith("jtongue") or src == "geometry._palate") and src != "jtongue.cli" \
                and dst in ("fitting", "data_synthetic"):
            bad.append(f"{where}: jtongue uses fitting and data_synthetic only in its CLI")
        elif src == "data_synthetic" and dst == "fitting":
            bad.append(f"{where}: data_synthetic uses jtongue only")
        elif src in ALLOWED and dst != src and imp.target not in HELPERS \
                and dst not in ALLOWED[src]:
            allowed = ", ".join(sorted(ALLOWED[src])) or "no other subpackage"
            bad.append(f"{where}: {src} may import {allowed} (and the helpers)")
    return bad


def test_layer_check_reports_planted_violations():
    planted = [
        Import("jtongue.tessellate._mesh", "jtongue.geometry", "t.py", 1),
        Import("jtongue.geometry._palate", "jtongue.geometry._section", "t.py", 2),
        Import("jtongue.model._field", "jtongue", "t.py", 3),
        Import("jtongue.speech._text", "jtongue.model", "t.py", 4),
        Import("jtongue.render._figures", "fitting._fit", "t.py", 5),
        Import("jtongue._io", "jtongue.model", "t.py", 6),
        Import("data_synthetic.model", "fitting", "t.py", 7),
    ]
    allowed = [
        Import("jtongue.cli._main", "fitting._cli", "t.py", 8),
        Import("jtongue.geometry._section", "jtongue.tessellate", "t.py", 9),
        Import("jtongue.geometry._section", "jtongue.geometry._palate", "t.py", 10),
        Import("jtongue.speech._text", "jtongue._io", "t.py", 11),
        Import("jtongue.model._field", "jtongue.model._skeleton", "t.py", 12),
        Import("fitting._fit", "jtongue.geometry", "t.py", 13),
    ]
    bad = _layer_violations(planted + allowed)
    assert [line.split(" (t.py:")[1].split(")")[0] for line in bad] == [
        str(i) for i in range(1, 8)], bad


def test_layers_depend_one_way():
    bad = _layer_violations(IMPORTS)
    assert bad == [], "layering broken:\n" + "\n".join(bad)


def test_every_module_belongs_to_a_known_layer():
    # A new subpackage must be placed in the layering above, not slip past it.
    layers = {_layer(m) for m in MODULES}
    known = set(ALLOWED) | set(PACKAGES) | {"jtongue.cli", "jtongue.__main__"}
    assert layers <= known, sorted(layers - known)


_IMPORT_SCRIPT = r"""
import importlib, json, sys
import matplotlib
def state():
    import jax
    return {"x64": bool(jax.config.jax_enable_x64),
            "pyplot": "matplotlib.pyplot" in sys.modules,
            "backend": backend()}
def backend():
    # The raw setting: reading rcParams["backend"] would resolve an unset backend (and load
    # pyplot); unset is a sentinel object.
    value = dict.__getitem__(matplotlib.rcParams, "backend")
    return value if isinstance(value, str) else "unset"
report = {"before": state()}
import jtongue, fitting, data_synthetic
report["packages"] = state()
for name in sys.argv[1:]:
    importlib.import_module(name)
report["modules"] = state()
print(json.dumps(report))
"""


@pytest.mark.parametrize("backend", [None, "svg"])
def test_importing_changes_no_process_setting(backend):
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if backend is not None:
        env["MPLBACKEND"] = backend
    modules = sorted(m for m in MODULES if m != "jtongue.__main__")  # __main__ runs the CLI
    proc = subprocess.run([sys.executable, "-c", _IMPORT_SCRIPT, *modules], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    before = report["before"]
    assert before["x64"] is False and before["pyplot"] is False
    for when in ("packages", "modules"):
        assert report[when] == before, (when, report)
