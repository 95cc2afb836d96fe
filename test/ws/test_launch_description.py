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

import pytest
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


def _launch_tree() -> ast.Module:
    path = Path(get_package_share_directory('stewart_sim')) / 'launch' / 'sim.launch.py'
    return ast.parse(path.read_text())


def test_launch_file_ends_the_launch_when_the_run_or_a_node_ends() -> None:
    """Every node's exit, run_end's (the run is complete) first of all, is a Shutdown."""
    tree = _launch_tree()
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    assert {'OnProcessExit', 'RegisterEventHandler', 'EmitEvent', 'Shutdown'} <= names
    handler = next(f for f in tree.body if isinstance(f, ast.FunctionDef)
                   and f.name == '_shutdown_when_done')
    exit_calls = [c for c in ast.walk(handler) if isinstance(c, ast.Call)
                  and isinstance(c.func, ast.Name) and c.func.id == 'OnProcessExit']
    assert [k.arg for k in exit_calls[0].keywords] == ['target_action', 'on_exit']
    nodes = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == '_nodes')
    strings = {c.value for c in ast.walk(nodes) if isinstance(c, ast.Constant)}
    assert 'run_end' in strings                      # the run's end is a process that exits
    calls = {c.func.id for c in ast.walk(nodes) if isinstance(c, ast.Call)
             and isinstance(c.func, ast.Name)}
    assert {'_shutdown_when_done', 'launch_bag_path'} <= calls
    assert 'description' in strings                  # RViz: robot_description and /tf
    resolve_executable('stewart_sim', 'run_end')
    resolve_executable('stewart_sim', 'description')


def test_launch_packages_are_imported_only_by_the_launch_file() -> None:
    """``launch``/``launch_ros`` are not installable here: no module of the suite imports them."""
    root = Path(__file__).resolve().parents[2] / 'src'
    modules = [d for d in root.glob('*/*') if d.name == d.parent.name]
    for path in (p for d in modules for p in d.rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            mods = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                    [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            assert not any(m.split('.')[0] in ('launch', 'launch_ros') for m in mods), path


def test_default_bag_path_is_unique_per_launch() -> None:
    import datetime as dt

    from stewart_sim.engines.run_end import launch_bag_path

    t = dt.datetime(2026, 1, 2, 3, 4, 5)
    a, b = launch_bag_path('heave_300mm', t, 100), launch_bag_path('heave_300mm', t, 101)
    assert a != b and a.name == 'bag' and a.parts[0] == 'runs'
    assert a.parent.name == '20260102-030405-100_heave_300mm_launch'
    assert launch_bag_path('x', t + dt.timedelta(seconds=1), 100) != launch_bag_path('x', t, 100)


class _Action:
    """Stand-in for a ``launch`` action: keeps its arguments."""

    def __init__(self, *args, **kwargs) -> None:  # noqa: ANN002, ANN003
        self.args, self.kwargs = args, kwargs


def _stub_launch_modules(monkeypatch) -> None:  # noqa: ANN001
    """Install minimal ``launch``/``launch_ros`` modules (not installable here)."""
    import types

    def module(name: str, **attrs) -> None:  # noqa: ANN003
        mod = types.ModuleType(name)
        mod.__dict__.update(attrs)
        monkeypatch.setitem(__import__('sys').modules, name, mod)

    class LaunchConfiguration:
        def __init__(self, name: str) -> None:
            self.name = name

        def perform(self, context: dict) -> str:
            return context[self.name]

    kinds = {n: type(n, (_Action,), {}) for n in (
        'LaunchDescription', 'DeclareLaunchArgument', 'EmitEvent', 'OpaqueFunction',
        'RegisterEventHandler', 'SetEnvironmentVariable', 'OnProcessExit', 'Shutdown', 'Node')}
    module('launch', LaunchDescription=kinds['LaunchDescription'])
    module('launch.actions', **{n: kinds[n] for n in (
        'DeclareLaunchArgument', 'EmitEvent', 'OpaqueFunction', 'RegisterEventHandler',
        'SetEnvironmentVariable')})
    module('launch.event_handlers', OnProcessExit=kinds['OnProcessExit'])
    module('launch.events', Shutdown=kinds['Shutdown'])
    module('launch.substitutions', LaunchConfiguration=LaunchConfiguration)
    module('launch_ros')
    module('launch_ros.actions', Node=kinds['Node'])


def test_launch_file_run_with_stand_in_launch_modules(monkeypatch, tmp_path: Path) -> None:  # noqa: ANN001
    """Run the installed launch file's functions against stand-ins of ``launch``'s classes.

    What it builds: the DDS engine's nodes with their parameters, the description and run_end
    nodes, and for each node an ``OnProcessExit`` handler emitting ``Shutdown``, registered
    before any node starts.
    """
    import importlib.util

    _stub_launch_modules(monkeypatch)
    path = Path(get_package_share_directory('stewart_sim')) / 'launch' / 'sim.launch.py'
    spec_ = importlib.util.spec_from_file_location('sim_launch_under_test', path)
    launch_file = importlib.util.module_from_spec(spec_)
    spec_.loader.exec_module(launch_file)
    description = launch_file.generate_launch_description()
    actions = description.args[0]
    declared = {a.args[0] if a.args else a.kwargs.get('name'): a.kwargs['default_value']
                for a in actions if type(a).__name__ == 'DeclareLaunchArgument'}
    opaque = next(a for a in actions if type(a).__name__ == 'OpaqueFunction')
    context = {**declared, 'bag': str(tmp_path / 'bag'), 'compensation': 'on'}
    built = opaque.kwargs['function'](context)
    handlers = [a for a in built if type(a).__name__ == 'RegisterEventHandler']
    nodes = [a for a in built if type(a).__name__ == 'Node']
    assert built[:len(handlers)] == handlers                    # registered before the nodes
    spec = build_run_spec('heave_300mm', compensation=True)
    expected = [(n.executable, n.parameters) for n in node_launches(spec, tmp_path / 'bag')]
    got = [(n.kwargs['executable'], n.kwargs['parameters'][0]) for n in nodes]
    assert got[:len(expected)] == expected
    assert [e for e, _ in got[len(expected):]] == ['description', 'run_end']
    assert got[-1][1]['recorded_topics'] == list(spec.recorded_topics)
    assert {id(h.args[0].kwargs['target_action']) for h in handlers} == {id(n) for n in nodes}
    for h in handlers:
        (emit,) = h.args[0].kwargs['on_exit']
        assert type(emit.kwargs['event']).__name__ == 'Shutdown'


@pytest.mark.parametrize('chosen', [None, '/home/me/my_profile.xml'])
def test_launch_file_gives_the_discovery_profile_unless_one_was_chosen(
        monkeypatch, chosen: str | None) -> None:  # noqa: ANN001
    """Launched nodes get the suite's Fast DDS discovery profile, as the orchestrator's do."""
    import importlib.util

    from stewart_ros.discovery import PROFILE_PATH, PROFILE_VARIABLES

    _stub_launch_modules(monkeypatch)
    for name in PROFILE_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    if chosen is not None:
        monkeypatch.setenv('FASTDDS_DEFAULT_PROFILES_FILE', chosen)
    path = Path(get_package_share_directory('stewart_sim')) / 'launch' / 'sim.launch.py'
    spec_ = importlib.util.spec_from_file_location('sim_launch_under_test', path)
    launch_file = importlib.util.module_from_spec(spec_)
    spec_.loader.exec_module(launch_file)
    actions = launch_file.generate_launch_description().args[0]
    env = {a.args[0]: a.args[1] for a in actions
           if type(a).__name__ == 'SetEnvironmentVariable'}
    assert env.get('FASTRTPS_DEFAULT_PROFILES_FILE') == (
        str(PROFILE_PATH) if chosen is None else None)
