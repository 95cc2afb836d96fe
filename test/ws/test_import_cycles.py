"""No file-level import cycle between the project's own modules in src/ (issue #22).

A static graph, read with :mod:`ast` (nothing is imported): one node per ``.py`` file of the
packages under ``src/<package>/<package>/``, one edge per import of another project module,
wherever the import stands — module level, inside a function (a deferred import hides a cycle,
it does not remove it) or under ``if TYPE_CHECKING``. ``from a.b import c`` is an edge to the
module ``a.b.c`` when that file exists, else to ``a.b`` (the module or package ``__init__`` that
defines ``c``); relative imports are resolved against the importing file's package. A package's
``__init__`` is not added as an implicit edge of importing one of its submodules: the cycles
reported are between files that name each other.
"""
from __future__ import annotations

import ast
from pathlib import Path
from typing import Dict, Iterator, List, Set

ROOT = Path(__file__).resolve().parents[2]


def project_modules(src: Path) -> Dict[str, Path]:
    """Map each dotted module name of the packages under ``src`` to its file."""
    modules: Dict[str, Path] = {}
    for pkg_dir in sorted(p for p in src.glob('*/*') if (p / '__init__.py').is_file()):
        for path in sorted(pkg_dir.rglob('*.py')):
            parts = list(path.relative_to(pkg_dir.parent).with_suffix('').parts)
            if parts[-1] == '__init__':
                parts.pop()
            modules['.'.join(parts)] = path
    return modules


def _package_of(name: str, path: Path) -> str:
    """Return the package a relative import in ``path`` (module ``name``) is resolved against."""
    return name if path.name == '__init__.py' else name.rpartition('.')[0]


def _imported_names(name: str, path: Path) -> Iterator[str]:
    """Yield every dotted name ``path`` imports (``a.b.c`` for ``from a.b import c``)."""
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                package = _package_of(name, path).split('.')
                keep = len(package) - (node.level - 1)
                base = '.'.join(package[:keep] + ([base] if base else []))
            # a.b.c if c is a submodule, else the walk up in import_graph finds a.b
            yield from (f'{base}.{alias.name}' if base else alias.name for alias in node.names)


def import_graph(src: Path) -> Dict[str, Set[str]]:
    """Return module -> the project modules it imports (self-imports dropped)."""
    modules = project_modules(src)
    graph: Dict[str, Set[str]] = {}
    for name, path in modules.items():
        targets: Set[str] = set()
        for imported in _imported_names(name, path):
            # the nearest project module: a.b.c if it is a file, else a.b (which defines c)
            candidate = imported
            while candidate and candidate not in modules:
                candidate = candidate.rpartition('.')[0]
            if candidate and candidate != name:
                targets.add(candidate)
        graph[name] = targets
    return graph


def tangles(graph: Dict[str, Set[str]]) -> List[Set[str]]:
    """Return the strongly connected components of more than one module (Tarjan's algorithm).

    Every module of such a component reaches every other one by imports: each is in a cycle.
    """
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on_stack: Set[str] = set()
    components: List[Set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(components, key=min)


def cycles(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Return one shortest cycle (``[a, b, ..., a]``) per tangle, from its smallest module."""
    return [_shortest_cycle(graph, c) for c in tangles(graph)]


def _shortest_cycle(graph: Dict[str, Set[str]], component: Set[str]) -> List[str]:
    start = min(component)
    parents: Dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & component):
                if w == start:          # back at the start: walk the parents to it
                    path = [v]
                    while path[-1] != start:
                        path.append(parents[path[-1]])
                    return path[::-1] + [start]
                if w not in parents:
                    parents[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f'no cycle through {start} in its own component')  # cannot happen


def test_graph_sees_the_packages() -> None:
    graph = import_graph(ROOT / 'src')
    assert {'stewart_model', 'stewart_ros', 'stewart_control', 'stewart_sim'} <= set(graph)
    assert 'stewart_sim.cli.main' in graph       # subpackages are walked
    assert sum(len(t) for t in graph.values()) > 100


def test_no_import_cycle_in_src() -> None:
    graph = import_graph(ROOT / 'src')
    found = tangles(graph)
    lines = [f'  {" -> ".join(_shortest_cycle(graph, c))}\n'
             f'    all in this tangle: {", ".join(sorted(c))}' for c in found]
    assert not found, 'import cycles between files in src/:\n' + '\n'.join(lines)


def _write(root: Path, rel: str, text: str) -> None:
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding='utf-8')


def test_detector_finds_deferred_relative_and_from_package_cycles(tmp_path: Path) -> None:
    src = tmp_path / 'src'
    _write(src, 'pk/pk/__init__.py', '')
    _write(src, 'pk/pk/a.py', 'def f():\n    from pk.sub import b\n    return b\n')
    _write(src, 'pk/pk/sub/__init__.py', '')
    _write(src, 'pk/pk/sub/b.py', 'from ..c import X\n')
    _write(src, 'pk/pk/c.py', 'import pk.a\nX = 1\n')
    _write(src, 'pk/pk/d.py', 'from pk.c import X\n')          # imports into the cycle: not in it
    _write(src, 'pk/pk/e.py', 'from pk import f\n')
    _write(src, 'pk/pk/__init__.py', 'from pk.e import *\nf = 1\n')
    graph = import_graph(src)
    assert graph['pk.sub.b'] == {'pk.c'}
    assert graph['pk.d'] == {'pk.c'}
    assert cycles(graph) == [['pk', 'pk.e', 'pk'], ['pk.a', 'pk.sub.b', 'pk.c', 'pk.a']]


def test_detector_passes_a_tree_without_cycles(tmp_path: Path) -> None:
    src = tmp_path / 'src'
    _write(src, 'pk/pk/__init__.py', 'from pk.a import A\n')
    _write(src, 'pk/pk/a.py', 'import os\nfrom pk import b\nA = b.B\n')
    _write(src, 'pk/pk/b.py', 'B = 2\n')
    assert cycles(import_graph(src)) == []
