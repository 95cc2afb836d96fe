"""The plant's default start gate finds its peers by role, in-process (issue #23, item 1).

A foreign subscriber of every plant output (as PlotJuggler is) opens nothing; the gate names
the nodes still missing in the plant's report, which is start-up and not a stall; it opens
when the controller subscribes ``/legs/state`` and the trajectory ``/clock``.
"""
from __future__ import annotations

from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from stewart_interfaces.msg import ActuatorCurrents, LegState, LockstepReport
from stewart_ros.lockstep import START_GATE
from stewart_ros.topics import QOS_CLOCK, QOS_STREAM, TOPIC_CLOCK, TOPIC_CURRENTS, TOPIC_LEG_STATE
from stewart_sim.plant.node import PlantNode


class Subscriber(Node):
    """A node named ``name`` that keeps the LegState and /clock it gets."""

    def __init__(self, context, name: str, legs: bool = True, clock: bool = True) -> None:  # noqa: ANN001
        super().__init__(name, context=context)
        self.legs: list[LegState] = []
        self.clock: list[Clock] = []
        if legs:
            self.create_subscription(LegState, TOPIC_LEG_STATE, self.legs.append, QOS_STREAM)
        if clock:
            self.create_subscription(Clock, TOPIC_CLOCK, self.clock.append, QOS_CLOCK)


def test_a_foreign_subscriber_opens_nothing_and_the_gate_names_who_is_missing(harness) -> None:
    plant = harness.add(PlantNode(context=harness.context, parameter_overrides=[
        Parameter('stall_warning_s', value=0.2)]))
    foreign = harness.add(Subscriber(harness.context, 'plotjuggler'))
    commander = harness.add(Node('commander', context=harness.context))
    commander.create_publisher(ActuatorCurrents, TOPIC_CURRENTS, QOS_STREAM)
    harness.spin_for(1.5)
    assert not plant._gate.is_open
    assert not foreign.legs and not foreign.clock
    report = plant.reporter
    assert report.waiting_for.startswith(START_GATE)
    assert 'controller' in report.waiting_for and 'trajectory' in report.waiting_for
    # Start-up, not a stall, though it lasted longer than stall_warning_s.
    assert report.state == LockstepReport.STATE_RUNNING and report.peer == ''

    controller = harness.add(Subscriber(harness.context, 'controller', clock=False))
    assert harness.spin_until(lambda: 'controller' not in report.waiting_for)
    assert not plant._gate.is_open
    assert 'trajectory' in report.waiting_for
    harness.spin_for(0.3)
    assert not controller.legs

    trajectory = harness.add(Subscriber(harness.context, 'trajectory', legs=False))
    assert harness.spin_until(lambda: plant._gate.is_open)
    assert harness.spin_until(lambda: controller.legs and trajectory.clock and foreign.legs)
    harness.spin_for(0.2)
    # Step 0 once to each reader; the plant now waits for the controller's first command.
    assert len(controller.legs) == len(trajectory.clock) == len(foreign.legs) == 1
    assert report.waiting_for == f'{TOPIC_CURRENTS} step 0 (controller)'
    assert report.peer == 'controller'
