"""Launch a scenario: ``ros2 launch stewart_sim sim.launch.py scenario:=heave_300mm``.

For users with a real ROS 2 Jazzy install: the same nodes with the same parameters as
``stewart-sim run``.

The node list comes from :func:`stewart_sim.engines.dds.node_launches` of the scenario's
:class:`~stewart_sim.engines.scenario.RunSpec` — the list ``stewart-sim run --engine dds``
starts — so the two cannot drift apart. Launch arguments: ``scenario`` (default heave_300mm),
``bag`` (the bag directory to create, default ``runs/<time>-<pid>_<scenario>_launch/bag``,
unique per launch: :func:`stewart_sim.engines.run_end.launch_bag_path`),
``feedforward_model``, ``compensation`` (on/off), ``plant_params``, ``controller_params``,
``realtime`` (true/false), ``description`` (true/false, default true: the ``description``
node's ``robot_description`` and, where ``tf2_msgs`` is installed, ``/tf`` of the plant's true
pose, for RViz).

The end of the run ends the launch: the ``run_end`` node (:mod:`stewart_sim.engines.run_end`)
exits once plant, controller and trajectory finished and the recorder holds every message
they published (the orchestrator's test), and its exit, like the exit of any node of the run
(a bad parameter, a crash), is turned into ``Shutdown``: every node gets SIGINT and the
recorder closes the bag. Analyse the bag afterwards with ``stewart-sim analyse BAG``.

DDS stays on this machine unless you chose otherwise: ROS_AUTOMATIC_DISCOVERY_RANGE defaults to
LOCALHOST here, as everywhere in the suite, and Fast DDS gets the suite's discovery profile
(``stewart_ros.discovery``) unless you chose a profile file. Two launches at once need two
ROS_DOMAIN_IDs (the nodes refuse a second publisher of their topics).

(The ``launch`` packages are not on PyPI, so this file is not run by the suite's tests: they
are imported only when it runs, and ``test/ws/test_launch_description.py`` reads its
structure and checks what it starts.)
"""
from __future__ import annotations

import os

from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, OpaqueFunction,
                            RegisterEventHandler, SetEnvironmentVariable)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from stewart_ros.discovery import PROFILE_PATH, PROFILE_VARIABLES

ARGUMENTS = (
    ('scenario', 'heave_300mm', 'scenario of config/scenarios.yaml'),
    ('bag', '', 'bag directory to create (default runs/<time>-<pid>_<scenario>_launch/bag)'),
    ('feedforward_model', '', 'none | rigid | enhanced | exact'),
    ('compensation', '', 'on | off'),
    ('plant_params', '', 'platform YAML the plant simulates'),
    ('controller_params', '', 'platform YAML the controller believes in'),
    ('realtime', 'false', 'wall-clock timing instead of lockstep'),
    ('description', 'true', 'also robot_description and /tf of the plant (description node)'),
)


def _nodes(context, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN201
    from stewart_sim.engines.dds import node_launches
    from stewart_sim.engines.run_end import launch_bag_path
    from stewart_sim.engines.scenario import build_run_spec

    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    comp = arg('compensation')
    spec = build_run_spec(
        arg('scenario'), realtime=arg('realtime').lower() == 'true',
        feedforward_model=arg('feedforward_model') or None,
        compensation=None if not comp else comp == 'on',
        plant_params=arg('plant_params') or None,
        controller_params=arg('controller_params') or None)
    bag = arg('bag') or str(launch_bag_path(spec.scenario))
    os.makedirs(os.path.dirname(os.path.abspath(bag)), exist_ok=True)
    launches = [(n.name, Node(package=n.package, executable=n.executable, name=n.name,
                              parameters=[n.parameters], output='screen'))
                for n in node_launches(spec, bag)]
    if arg('description').lower() == 'true':
        launches.append(('description', Node(
            package='stewart_sim', executable='description', name='description',
            output='screen',
            parameters=[{'params_file': spec.sections['plant'].get('params_file', '')}])))
    launches.append(('run_end', Node(
        package='stewart_sim', executable='run_end', name='run_end', output='screen',
        parameters=[{'recorded_topics': list(spec.recorded_topics),
                     'timing_mode': spec.timing_mode}])))
    # The handlers first: registered before any process can exit.
    return [*(_shutdown_when_done(name, node) for name, node in launches),
            *(node for _, node in launches)]


def _shutdown_when_done(name, node):  # noqa: ANN001, ANN202
    """End the launch when ``node`` exits: the run is over (run_end) or cannot go on."""
    return RegisterEventHandler(OnProcessExit(
        target_action=node,
        on_exit=[EmitEvent(event=Shutdown(reason=f'{name} exited'))]))


def generate_launch_description() -> LaunchDescription:
    """Declare the arguments, keep DDS on loopback, start the scenario's nodes."""
    args = [DeclareLaunchArgument(name, default_value=default, description=text)
            for name, default, text in ARGUMENTS]
    env = [] if 'ROS_AUTOMATIC_DISCOVERY_RANGE' in os.environ else [
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')]
    if not any(name in os.environ for name in PROFILE_VARIABLES):   # the user's own wins
        env.append(SetEnvironmentVariable(PROFILE_VARIABLES[0], str(PROFILE_PATH)))
    return LaunchDescription([*args, *env, OpaqueFunction(function=_nodes)])
