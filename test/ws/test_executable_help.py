"""``--help`` / ``-h`` on every installed executable: its options or parameters, exit 0.

``plant --help`` used to start a plant and ``recorder --help`` to record into a new folder
(issue #23, measured item 8). Every console script of every package is run as a user runs it,
in an empty working directory: it must print its usage (a node: every parameter of its table,
with type, default and unit), exit 0, start no node and leave no file.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from stewart_sim.engines.procs import resolve_executable, ros_environment

ROOT = Path(__file__).resolve().parents[2]


def _console_scripts() -> list[tuple[str, str]]:
    """(package, executable) of every ``console_scripts`` entry of src/*/setup.py."""
    found = []
    for setup in sorted(ROOT.glob('src/*/setup.py')):
        for exe in re.findall(r"'([\w-]+) = [\w.]+:\w+'", setup.read_text(encoding='utf-8')):
            found.append((setup.parent.name, exe))
    return found


def _node_tables() -> dict[str, tuple]:
    from stewart_control.controller_node import parameter_table
    from stewart_sim.bags import recorder_node, replay_node
    from stewart_sim.plant import node as plant_node
    from stewart_sim.trajectory import node as trajectory_node

    return {'plant': plant_node.PARAMETERS, 'controller': parameter_table(),
            'trajectory': trajectory_node.PARAMETERS, 'recorder': recorder_node.PARAMETERS,
            'replay': replay_node.PARAMETERS}


def test_every_node_executable_is_covered() -> None:
    assert set(_node_tables()) <= {exe for _, exe in _console_scripts()}
    assert {'stewart-sim', 'analyse', 'interfaces_demo'} <= {e for _, e in _console_scripts()}


@pytest.mark.parametrize('flag', ['--help', '-h'])
@pytest.mark.parametrize(('package', 'executable'), _console_scripts())
def test_help_prints_usage_exits_0_and_starts_nothing(package: str, executable: str, flag: str,
                                                      tmp_path: Path) -> None:
    exe = resolve_executable(package, executable)
    out = subprocess.run([str(exe), flag], env=ros_environment(), cwd=tmp_path,
                         capture_output=True, text=True, timeout=120,
                         stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert 'usage:' in out.stdout
    assert list(tmp_path.iterdir()) == []                    # no bag, no log, no file
    assert 'ready' not in out.stderr and '[INFO]' not in out.stderr, out.stderr
    table = _node_tables().get(executable)
    if table is not None:
        for p in table:
            line = next((ln for ln in out.stdout.splitlines()
                         if ln.strip().startswith(f'{p.name}: ')), None)
            assert line is not None, f'{p.name} missing from {executable} {flag}'
            assert p.type_name in line and (p.unit in line if p.unit else True), line


def test_a_help_inside_ros_args_is_left_to_rcl() -> None:
    from stewart_ros.node import help_requested

    assert help_requested(['plant', '--help'])
    assert help_requested(['plant', '-h', '--ros-args', '-p', 'rate_hz:=10'])
    assert not help_requested(['plant', '--ros-args', '-p', 'rate_hz:=10'])
    assert not help_requested(['plant', '--ros-args', '--help'])   # rcl refuses it itself
    assert help_requested(['plant', '--ros-args', '-p', 'a:=1', '--', '--help'])
