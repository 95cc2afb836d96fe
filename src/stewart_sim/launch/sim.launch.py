"""Launch a scenario: ``ros2 launch stewart_sim sim.launch.py scenario:=heave_300mm``.

For users with a real ROS 2 Jazzy install: the same nodes with the same parameters as
``stewart-sim run``.

The node list comes from :func:`stewart_sim.engines.dds.node_launches` of the scenario's
:class:`~stewart_sim.engines.scenario.RunSpec` — the list ``stewart-sim run --engine dds``
starts — so the two cannot drift apart. Launch arguments: ``scenario`` (default heave_300mm),
``bag`` (the bag directory to create, default ``runs/<scenario>_bag``), ``feedforward_model``,
``compensation`` (on/off), ``plant_params``, ``controller_params``, ``realtime`` (true/false).
Unlike ``stewart-sim run`` this launch does not stop the nodes at the end of the run (Ctrl-C)
and does not analyse the bag (``stewart-sim analyse BAG``).

DDS stays on this machine unless you chose otherwise: ROS_AUTOMATIC_DISCOVERY_RANGE defaults to
LOCALHOST here, as everywhere in the suite.

(The ``launch`` packages are not on PyPI, so this file is not run by the suite's tests; what
it starts is: ``test/ws/test_launch_description.py``.)
"""
from __future__ import annotations

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN201
    from stewart_sim.engines.dds import node_launches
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
    bag = arg('bag') or os.path.join('runs', f'{spec.scenario}_bag')
    return [Node(package=n.package, executable=n.executable, name=n.name,
                 parameters=[n.parameters], output='screen')
            for n in node_launches(spec, bag)]


def generate_launch_description() -> LaunchDescription:
    """Declare the arguments, keep DDS on loopback, start the scenario's nodes."""
    args = [DeclareLaunchArgument(name, default_value=default, description=text) for
            name, default, text in (
                ('scenario', 'heave_300mm', 'scenario of config/scenarios.yaml'),
                ('bag', '', 'bag directory to create (default runs/<scenario>_bag)'),
                ('feedforward_model', '', 'none | rigid | enhanced | exact'),
                ('compensation', '', 'on | off'),
                ('plant_params', '', 'platform YAML the plant simulates'),
                ('controller_params', '', 'platform YAML the controller believes in'),
                ('realtime', 'false', 'wall-clock timing instead of lockstep'))]
    env = [] if 'ROS_AUTOMATIC_DISCOVERY_RANGE' in os.environ else [
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')]
    return LaunchDescription([*args, *env, OpaqueFunction(function=_nodes)])
