"""Every shipped parameter file sets only parameters its node declares, with valid values.

The shipped controller.yaml once set ``demand_wait_timeout_s`` and ``wait_for_first_demand``,
which the node does not declare: rclpy ignored them without a word (issue #23, measured item 8).
Covers the ROS parameter files (``NODE: ros__parameters:``) of src/*/config and the node
sections of the scenarios file.
"""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from stewart_ros.params import ROS_BUILTIN_PARAMETERS, validate_value

ROOT = Path(__file__).resolve().parents[2]


def _tables() -> dict[str, dict]:
    from stewart_control.controller_node import parameter_table
    from stewart_sim.bags import recorder_node, replay_node
    from stewart_sim.plant import node as plant_node
    from stewart_sim.trajectory import node as trajectory_node

    tables = {'plant': plant_node.PARAMETERS, 'controller': parameter_table(),
              'trajectory': trajectory_node.PARAMETERS, 'recorder': recorder_node.PARAMETERS,
              'replay': replay_node.PARAMETERS}
    return {node: {p.name: p for p in table} for node, table in tables.items()}


def _ros_parameter_files() -> list[Path]:
    files = []
    for path in sorted(ROOT.glob('src/*/config/*.yaml')):
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
        if isinstance(data, dict) and any(isinstance(v, dict) and 'ros__parameters' in v
                                          for v in data.values()):
            files.append(path)
    return files


def _check(node: str, values: dict, where: str) -> None:
    table = _tables()[node]
    unknown = sorted(set(values) - set(table) - set(ROS_BUILTIN_PARAMETERS))
    assert not unknown, f'{where}: {node} does not declare {unknown}'
    for name, value in values.items():
        if name in table:
            validate_value(table[name], value)      # raises, naming it, when invalid


def test_the_shipped_parameter_files_are_found() -> None:
    names = {p.name for p in _ros_parameter_files()}
    assert {'controller.yaml', 'trajectory.yaml'} <= names


@pytest.mark.parametrize('path', _ros_parameter_files(), ids=lambda p: p.name)
def test_a_parameter_file_holds_only_declared_parameters(path: Path) -> None:
    data = yaml.safe_load(path.read_text(encoding='utf-8'))
    for node, section in data.items():
        assert node in _tables(), f'{path.name}: no node {node!r}'
        _check(node, section['ros__parameters'] or {}, path.name)


def test_the_scenarios_set_only_declared_parameters() -> None:
    path = ROOT / 'src' / 'stewart_sim' / 'config' / 'scenarios.yaml'
    scenarios = yaml.safe_load(path.read_text(encoding='utf-8'))
    for name, scenario in scenarios.items():
        for node in ('plant', 'controller', 'trajectory', 'recorder'):
            _check(node, scenario.get(node) or {}, f'scenarios.yaml {name}')


def test_an_undeclared_parameter_fails_the_check() -> None:
    with pytest.raises(AssertionError, match='wait_for_first_demand'):
        _check('controller', {'wait_for_first_demand': True}, 'probe')
