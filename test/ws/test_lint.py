"""ruff and mypy find nothing, with the configuration of the root pyproject.toml.

ruff checks pycodestyle, pyflakes, pydocstyle (numpy convention, ament_pep257's ignore list)
and McCabe complexity (at most 15 a function, not in bench/) on src/, test/, bench/ and
tools/; mypy checks the four packages under src/; no function in src/ is longer than
:data:`MAX_FUNCTION_LINES` (issue #22: a maintainer reads a function whole). Both run
from the environment's bin directory (the directory of ``sys.executable``, searched first), as
the lock installs them there. A finding fails the test and is shown in the failure message.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import ast

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: What ruff checks (mypy's files are listed in pyproject.toml).
RUFF_PATHS = ('src', 'test', 'bench', 'tools')
#: The longest function in src/, from its ``def`` line to its last line, docstring included.
MAX_FUNCTION_LINES = 60


def _tool(name: str) -> str:
    """Return the path of ``name``: the environment's bin directory first, then PATH."""
    bin_dir = str(Path(sys.executable).parent)     # not resolved: the venv's bin, not /usr/bin
    search = os.pathsep.join([bin_dir, os.environ.get('PATH', '')])
    found = shutil.which(name, path=search)
    if found is None:
        pytest.fail(f'{name}: not found in {bin_dir} or on PATH; it belongs in the lock '
                    '(requirements.in, tools/lock.sh).')
    return found


def _run(argv: list[str], timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)


def _check(name: str, out: subprocess.CompletedProcess[str]) -> None:
    """Fail with the tool's findings (its whole output) unless it exited 0."""
    if out.returncode != 0:
        pytest.fail(f'{name} exited {out.returncode}:\n{out.stdout}{out.stderr}'.rstrip(),
                    pytrace=False)


def test_ruff_finds_nothing() -> None:
    out = _run([_tool('ruff'), 'check', '--no-cache', '--output-format', 'concise',
                *RUFF_PATHS], 120)
    _check('ruff check', out)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_mypy_finds_nothing() -> None:
    # Cold (no .mypy_cache yet) about 1.5 min on the shared 2-core machine, seconds after.
    out = _run([_tool('mypy'), '--python-executable', sys.executable], 840)
    _check('mypy', out)


def _long_functions(root: Path, limit: int) -> list[str]:
    """Return ``file:line name (N lines)`` for every function of ``root`` over ``limit``."""
    found = []
    for path in sorted(root.rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                size = node.end_lineno - node.lineno + 1 if node.end_lineno else 0
                if size > limit:
                    found.append(f'{path.relative_to(root)}:{node.lineno} {node.name} '
                                 f'({size} lines)')
    return found


def test_no_function_in_src_is_over_the_line_limit() -> None:
    long = _long_functions(ROOT / 'src', MAX_FUNCTION_LINES)
    assert not long, 'functions over the limit, split them into named steps:\n' + '\n'.join(long)


def test_the_line_limit_check_finds_a_long_function(tmp_path: Path) -> None:
    body = '    x = 1\n'
    (tmp_path / 'at.py').write_text('def f():\n' + body * (MAX_FUNCTION_LINES - 1))
    (tmp_path / 'over.py').write_text('def g():\n' + body * MAX_FUNCTION_LINES)
    assert _long_functions(tmp_path, MAX_FUNCTION_LINES) == [
        f'over.py:1 g ({MAX_FUNCTION_LINES + 1} lines)']
