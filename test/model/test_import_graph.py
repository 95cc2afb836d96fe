"""No module of stewart_model imports in a circle, counting imports inside functions too.

A function-level import is still a dependency (it only runs later), so a cycle through one is
a cycle: the kernels must not reach back into the modules that call them. The graph is read
from the sources (ast), with ``if TYPE_CHECKING:`` blocks left out (annotations only). An
edge goes to the module a name is imported from, or to the submodule ``from pkg import
name`` names when ``name`` is one; the parent packages an import runs first are not edges
(every module would otherwise reach every other through ``stewart_model/__init__``).
"""
from __future__ import annotations

import ast
from pathlib import Path
from typing import Dict, Iterator, List, Set

ROOT = Path(__file__).resolve().parents[2] / 'src' / 'stewart_model'
PACKAGE = 'stewart_model'


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == 'TYPE_CHECKING') or (
        isinstance(test, ast.Attribute) and test.attr == 'TYPE_CHECKING')


def _imports(tree: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement, at any depth, outside ``if TYPE_CHECKING:`` blocks."""
    stack: List[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _graph() -> Dict[str, Set[str]]:
    files = {_module_name(p): p for p in (ROOT / PACKAGE).rglob('*.py')}
    graph: Dict[str, Set[str]] = {name: set() for name in files}
    for name, path in files.items():
        is_package = path.name == '__init__.py'
        for node in _imports(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = name if is_package else name.rpartition('.')[0]
                for _ in range(node.level - 1):
                    base = base.rpartition('.')[0]
                mod = node.module or ''
                base = (f'{base}.{mod}' if base and mod else base or mod) if node.level else mod
                targets = [f'{base}.{a.name}' if f'{base}.{a.name}' in files else base
                           for a in node.names]
            graph[name].update(t for t in targets if t in files and t != name)
    return graph


def _cycles(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on_stack: Set[str] = set()
    out: List[List[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_in_stewart_model() -> None:
    assert _cycles(_graph()) == []


def test_the_graph_sees_function_level_imports() -> None:
    # The check itself: the plant model imports the kernels inside a method, and that edge
    # is in the graph; a made-up back edge would make a cycle.
    graph = _graph()
    assert 'stewart_model.kernels' in graph['stewart_model.plant_dynamics']
    graph['stewart_model.kernels.layout'].add('stewart_model.plant_dynamics')
    graph['stewart_model.kernels'].add('stewart_model.kernels.layout')
    assert _cycles(graph)


def test_layout_imports_no_kernel_module() -> None:
    graph = _graph()
    assert not {m for m in graph['stewart_model.kernels.layout']
                if m.startswith('stewart_model.kernels')}
