"""The launch file starts what `stewart-sim run` starts.

The `launch` packages are not on PyPI, so `ros2 launch` itself cannot run here; what it would
start is checked instead.

Both take their node list from `engine_dds.node_launches(RunSpec)`. This test checks the
installed launch file uses that list (by reading it, since it cannot be imported without
`launch`), and that the list holds the orchestrator's nodes with every parameter of the
scenario, the same executables `ros2 run` resolves.
"""
from __future__ import annotations

import ast
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from stewart_sim.engines.dds import node_launches, param_args
from stewart_sim.engines.procs import resolve_executable
from stewart_sim.engines.scenario import NODES, build_run_spec


def test_installed_launch_file_builds_its_nodes_from_node_launches() -> None:
    path = Path(get_package_share_directory('stewart_sim')) / 'launch' / 'sim.launch.py'
    tree = ast.parse(path.read_text())
    imported = {a.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                and node.module == 'stewart_sim.engines.dds' for a in node.names}
    assert 'node_launches' in imported
    calls = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name)}
    assert {'node_launches', 'build_run_spec', 'Node'} <= calls
    assert 'generate_launch_description' in {f.name for f in tree.body
                                            if isinstance(f, ast.FunctionDef)}


def test_node_launches_are_the_runs_nodes_with_all_their_parameters(tmp_path: Path) -> None:
    for scenario in ('heave_300mm', 'roll_13deg'):
        spec = build_run_spec(scenario, feedforward_model='rigid', compensation=True)
        launches = node_launches(spec, tmp_path / 'bag')
        assert [(n.package, n.executable) for n in launches] == [
            ('stewart_sim', 'recorder')] + [(p, e) for p, e, _ in NODES]
        for n in launches:
            resolve_executable(n.package, n.executable)      # as ros2 run finds it
            expected = dict(spec.sections[n.name])
            if n.name == 'recorder':
                expected['output'] = str(tmp_path / 'bag')
            assert n.parameters == expected
            assert param_args(n.parameters)[0] == '--ros-args'
        ctrl = next(n for n in launches if n.name == 'controller').parameters
        assert ctrl['feedforward_model'] == 'rigid' and ctrl['coupling_compensation'] is True
        plant = next(n for n in launches if n.name == 'plant').parameters
        assert plant['end_time_s'] == spec.end_time_s > 0
