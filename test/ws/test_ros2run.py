"""Executables resolve the way `ros2 run PKG EXE` resolves them (ros2run.api.get_executable_path).

ros2run: prefix = ament_index_python.get_package_prefix(PKG); path = prefix/lib/PKG/EXE; it must be
a file and executable. Re-implemented independently here so that a wrong install layout fails.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from stewart_sim.engines.procs import ExecutableNotFoundError, resolve_executable

EXECUTABLES = {
    'stewart_sim': ['stewart-sim', 'interfaces_demo'],
}


@pytest.mark.parametrize(('package', 'executable'),
                         [(p, e) for p, exes in EXECUTABLES.items() for e in exes])
def test_executable_resolves_like_ros2_run(package: str, executable: str) -> None:
    expected = Path(get_package_prefix(package)) / 'lib' / package / executable
    assert expected.is_file() and os.access(expected, os.X_OK)
    assert resolve_executable(package, executable) == expected
    # The shebang names the interpreter that has rclpy (the venv's), so `ros2 run` works.
    shebang = expected.read_text().splitlines()[0]
    assert shebang.startswith('#!') and 'python' in shebang


def test_cli_runs_from_its_resolved_path(graph_env: dict[str, str]) -> None:
    out = subprocess.run([str(resolve_executable('stewart_sim', 'stewart-sim')), '--help'],
                         env=graph_env, capture_output=True, text=True, timeout=60, check=True)
    assert 'usage: stewart-sim' in out.stdout


def test_missing_executable_names_what_exists() -> None:
    with pytest.raises(ExecutableNotFoundError, match="No executable 'nope'.*interfaces_demo"):
        resolve_executable('stewart_sim', 'nope')


def test_missing_package_is_a_clear_error() -> None:
    with pytest.raises(ExecutableNotFoundError, match="Package 'no_such_pkg' not found"):
        resolve_executable('no_such_pkg', 'x')


@pytest.mark.parametrize('package', ['stewart_interfaces', 'stewart_model', 'stewart_control',
                                     'stewart_sim'])
def test_packages_are_in_the_ament_index(package: str) -> None:
    share = Path(get_package_share_directory(package))
    assert (share / 'package.xml').is_file()


def test_default_parameter_file_is_installed() -> None:
    share = Path(get_package_share_directory('stewart_model'))
    assert (share / 'config' / 'platform.yaml').is_file()
