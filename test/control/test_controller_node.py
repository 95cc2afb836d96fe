"""Controller node in-process.

Lockstep (no timeout, no fallback, stall report), parameters, service, bad input, realtime
staleness.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from support.spin import spin_until
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from stewart_ros import convert
from stewart_control.controller_node import ControllerNode
from stewart_ros.topics import (QOS_STATUS, QOS_STREAM, SERVICE_SET_FEEDFORWARD_MODEL,
                                    TOPIC_CONTROLLER_STATUS, TOPIC_CURRENTS, TOPIC_DEMAND,
                                    TOPIC_DEMAND_JOINT_STATES, TOPIC_LEG_STATE,
                                    TOPIC_POSE_ESTIMATE)
from stewart_interfaces.msg import (ActuatorCurrents, ControllerStatus, LegState,
                                    PlatformMotion, PoseEstimate)
from stewart_interfaces.srv import SetFeedforwardModel
from stewart_model.errors import ParameterError
from sensor_msgs.msg import JointState

DT_NS = 1_000_000


class Harness:
    """A test node publishing demands and legs, recording the controller's outputs."""

    def __init__(self, context, overrides):
        # This test node stands in for the plant: a count gate (the default names the plant).
        gate = Parameter('wait_for_subscribers', value=['/legs/currents=1'])
        self.controller = ControllerNode(context=context,
                                         parameter_overrides=[gate, *overrides])
        self.node = Node('controller_test', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.controller)
        self.executor.add_node(self.node)
        self.pub_demand = self.node.create_publisher(PlatformMotion, TOPIC_DEMAND, QOS_STREAM)
        self.pub_legs = self.node.create_publisher(LegState, TOPIC_LEG_STATE, QOS_STREAM)
        self.currents: list = []
        self.status: list = []
        self.estimates: list = []
        self.joints: list = []
        self.node.create_subscription(ActuatorCurrents, TOPIC_CURRENTS, self.currents.append,
                                      QOS_STREAM)
        self.node.create_subscription(ControllerStatus, TOPIC_CONTROLLER_STATUS,
                                      self.status.append, QOS_STATUS)
        self.node.create_subscription(PoseEstimate, TOPIC_POSE_ESTIMATE, self.estimates.append,
                                      QOS_STREAM)
        self.node.create_subscription(JointState, TOPIC_DEMAND_JOINT_STATES, self.joints.append,
                                      QOS_STREAM)
        self.z0 = self.controller.platform.neutral_height_m
        self.spin_until(lambda: self.pub_legs.get_subscription_count() > 0
                        and self.pub_demand.get_subscription_count() > 0
                        and self.node.count_publishers(TOPIC_CURRENTS) > 0
                        and len(self.status) > 0)

    def spin_until(self, condition, limit_s=10.0):
        """Spin until ``condition()`` holds or ``limit_s`` of wall time passed (a bound only)."""
        return spin_until(self.executor, condition, limit_s)

    def send_demand(self, k, pose=np.zeros(6)):
        self.pub_demand.publish(convert.motion_to_msg(k * DT_NS, pose, np.zeros(6), np.zeros(6),
                                                      self.z0))

    def send_legs(self, k, lengths):
        self.pub_legs.publish(convert.legs_to_msg(k * DT_NS, lengths, np.zeros(6), np.zeros(6)))

    def destroy(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.controller.destroy_node()


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def harness(context):
    h = Harness(context, [Parameter('monitor_rate_hz', value=0.0)])
    yield h
    h.destroy()


def _short_legs(harness, offset_m=-0.001):
    return harness.controller.platform.neutral_lengths_m + offset_m


def test_lockstep_one_command_per_step_and_idempotent_repeats(harness):
    legs = _short_legs(harness)
    harness.send_legs(0, legs)
    harness.spin_until(lambda: False, limit_s=0.2)
    assert harness.currents == []                          # waits for the demand of step 0
    harness.send_demand(0)
    assert harness.spin_until(lambda: len(harness.currents) == 1)
    first = harness.currents[0]
    assert first.step == 0 and convert.ns_from_stamp(first.header.stamp) == 0
    assert first.feedforward_model == 'enhanced'
    integral = harness.controller.core._pid.integral_a
    assert np.all(integral > 0)

    harness.send_legs(0, legs)                             # a repeated LegState: ignored
    harness.spin_until(lambda: False, limit_s=0.2)
    assert len(harness.currents) == 1
    np.testing.assert_array_equal(harness.controller.core._pid.integral_a, integral)

    harness.send_demand(1)                                 # demand first this time
    harness.send_legs(1, legs)
    assert harness.spin_until(lambda: len(harness.currents) == 2)
    second = harness.currents[1]
    assert second.step == 1 and convert.ns_from_stamp(second.header.stamp) == DT_NS
    assert np.all(harness.controller.core._pid.integral_a > integral)
    # Feedback grows by exactly one integral increment k_i e dt (dt from the stamps).
    np.testing.assert_allclose(np.subtract(second.feedback_a, first.feedback_a),
                               2700.0 * 0.001 * 1e-3, rtol=1e-9)
    assert harness.spin_until(lambda: len(harness.estimates) >= 2 and len(harness.joints) >= 2)
    assert harness.estimates[-1].converged
    assert list(harness.joints[-1].name) == [f'leg_{i}' for i in range(1, 7)]
    np.testing.assert_allclose(harness.joints[-1].position,
                               harness.controller.platform.neutral_lengths_m)


def test_step_number_comes_from_the_stamp(harness):
    legs = _short_legs(harness)
    harness.send_demand(42)
    harness.send_legs(42, legs)
    assert harness.spin_until(lambda: len(harness.currents) == 1)
    assert harness.currents[0].step == 42


def test_nan_demand_is_held_and_reported(harness):
    legs = _short_legs(harness)
    pose = np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    harness.send_demand(0, pose)
    harness.send_legs(0, legs)
    assert harness.spin_until(lambda: len(harness.currents) == 1)
    harness.send_demand(1, np.array([0.0, 0.0, math.nan, 0.0, 0.0, 0.0]))
    harness.send_legs(1, legs)
    assert harness.spin_until(lambda: len(harness.currents) == 2)
    cmd = harness.currents[1]
    assert all(math.isfinite(x) for x in cmd.total_a)
    np.testing.assert_allclose(cmd.demanded_length_m, harness.currents[0].demanded_length_m)
    assert harness.spin_until(lambda: any(not s.demand_valid for s in harness.status))
    bad = [s for s in harness.status if not s.demand_valid][-1]
    assert bad.rejected_demands == 1 and 'holding the last valid demand' in bad.message


def test_missing_demand_is_waited_for_and_reported_never_replaced(context):
    """Lockstep: no timeout and no 'latest demand' fallback.

    The wait is reported (wall clock) on /lockstep/report naming the trajectory, and the
    command uses the demand of its step.
    """
    from stewart_interfaces.msg import LockstepReport
    from stewart_ros.topics import QOS_REPORT, TOPIC_LOCKSTEP_REPORT

    h = Harness(context, [Parameter('stall_warning_s', value=0.2)])
    reports = []
    h.node.create_subscription(LockstepReport, TOPIC_LOCKSTEP_REPORT, reports.append,
                               QOS_REPORT)
    try:
        legs = _short_legs(h)
        h.send_demand(0)
        h.send_legs(0, legs)
        assert h.spin_until(lambda: len(h.currents) == 1)
        h.send_legs(1, legs)                                # its demand is late
        assert h.spin_until(lambda: any(r.state == LockstepReport.STATE_WAITING
                                        and r.peer == 'trajectory' for r in reports))
        late = [r for r in reports if r.state == LockstepReport.STATE_WAITING][-1]
        assert late.step == 1 and '/platform/demand stamped 0.001000 s' in late.waiting_for
        assert len(h.currents) == 1                         # nothing computed meanwhile
        pose = np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
        h.send_demand(1, pose)
        assert h.spin_until(lambda: len(h.currents) == 2)
        assert h.currents[1].step == 1
        np.testing.assert_allclose(h.currents[1].demanded_length_m,
                                   h.controller.platform.neutral_lengths_m, atol=0.2)
        assert not np.allclose(h.currents[1].demanded_length_m, h.currents[0].demanded_length_m)
    finally:
        h.destroy()


def test_parameters_validated_and_switched_at_run_time(harness):
    ctrl = harness.controller
    bad_model = ctrl.set_parameters([Parameter('feedforward_model', value='magic')])[0]
    assert not bad_model.successful
    assert "'none', 'rigid', 'enhanced', 'enhanced_paper', 'exact'" in bad_model.reason
    negative = ctrl.set_parameters([Parameter('kp_a_per_m', value=-5.0)])[0]
    assert not negative.successful
    read_only = ctrl.set_parameters([Parameter('timing_mode', value='realtime')])[0]
    assert not read_only.successful
    assert ctrl.core.config.kp_a_per_m == 870.0
    ok = ctrl.set_parameters([Parameter('kp_a_per_m', value=100.0),
                              Parameter('coupling_compensation', value=True)])[0]
    assert ok.successful
    assert ctrl.core.config.kp_a_per_m == 100.0 and ctrl.core.config.coupling_compensation


def test_set_feedforward_model_service(harness):
    client = harness.node.create_client(SetFeedforwardModel, SERVICE_SET_FEEDFORWARD_MODEL)
    assert harness.spin_until(lambda: client.service_is_ready())
    results = {}
    for model in ('rigid', 'bogus'):
        future = client.call_async(SetFeedforwardModel.Request(model=model))
        assert harness.spin_until(future.done)
        results[model] = future.result()
    assert results['rigid'].success and harness.controller.core.config.feedforward_model == 'rigid'
    assert harness.controller.get_parameter('feedforward_model').value == 'rigid'
    assert not results['bogus'].success and "'exact'" in results['bogus'].message
    harness.send_demand(0)
    harness.send_legs(0, _short_legs(harness))
    assert harness.spin_until(lambda: len(harness.currents) == 1)
    assert harness.currents[0].feedforward_model == 'rigid'


def test_invalid_start_parameter_names_it(context):
    with pytest.raises(ParameterError, match="feedforward_model: 'magic' is not valid"):
        ControllerNode(context=context,
                       parameter_overrides=[Parameter('feedforward_model', value='magic')])


def test_realtime_stale_legs_stop_feedback(context):
    h = Harness(context, [Parameter('timing_mode', value='realtime'),
                          Parameter('legstate_timeout_s', value=0.05),
                          Parameter('control_rate_hz', value=100.0)])
    try:
        # Realtime has a start gate too: no command before the peers are connected.
        assert h.spin_until(lambda: h.controller._gate.is_open)
        h.send_demand(0)
        assert h.spin_until(lambda: h.controller.io.latest_demand is not None)
        h.send_legs(0, _short_legs(h))
        assert h.spin_until(lambda: len(h.currents) >= 1)
        assert all(x > 0 for x in h.currents[0].feedback_a)
        # No more LegState: after the timeout the node keeps commanding, without feedback.
        assert h.spin_until(lambda: any(all(x == 0.0 for x in c.feedback_a)
                                        for c in h.currents))
        stale = [c for c in h.currents if all(x == 0.0 for x in c.feedback_a)][-1]
        np.testing.assert_allclose(stale.total_a, stale.feedforward_a)
        assert h.spin_until(lambda: any(not s.legs_fresh and 'feedback stopped' in s.message
                                        for s in h.status))

        def stale_count() -> int:
            return sum(all(x == 0.0 for x in c.feedback_a) for c in h.currents)
        # While stale it commands at the control rate (100 Hz: 20 in 0.2 s; >= 10 on a busy
        # machine), from its own timer, which stops once LegState comes again.
        n = stale_count()
        h.spin_until(lambda: False, 0.2)
        assert stale_count() >= n + 10
        h.send_legs(1, _short_legs(h))
        assert h.spin_until(lambda: h.currents and all(x > 0 for x in h.currents[-1].feedback_a))
        n = stale_count()
        h.spin_until(lambda: False, 0.03)         # < legstate_timeout_s: not stale again
        assert stale_count() == n and not h.controller._wall_stale
    finally:
        h.destroy()


def test_realtime_open_gate_without_legstate_is_reported(context):
    """An open gate with no LegState yet is a wait the report names (and the log, once long).

    A restarted controller whose LegState never came used to sit silent: nothing said what it
    waited for. The report says it until the first LegState arrives.
    """
    from stewart_interfaces.msg import LockstepReport
    from stewart_ros.topics import QOS_REPORT, TOPIC_LOCKSTEP_REPORT

    h = Harness(context, [Parameter('timing_mode', value='realtime'),
                          Parameter('stall_warning_s', value=0.2)])
    reports = []
    h.node.create_subscription(LockstepReport, TOPIC_LOCKSTEP_REPORT, reports.append,
                               QOS_REPORT)
    try:
        assert h.spin_until(lambda: h.controller._gate.is_open)

        def waits() -> list:
            return [r for r in reports if r.node == 'controller'
                    and r.waiting_for == '/legs/state: the first LegState (plant)']
        assert h.spin_until(lambda: any(r.state == LockstepReport.STATE_WAITING and r.peer ==
                                        'plant' and r.waited_s >= 0.2 for r in waits()))
        assert not h.currents                      # nothing to answer yet
        h.send_demand(0)
        h.send_legs(0, _short_legs(h))
        assert h.spin_until(lambda: len(h.currents) >= 1)
        n = len(reports)
        assert h.spin_until(lambda: any(r.node == 'controller' and r.waiting_for == ''
                                        and r.state == LockstepReport.STATE_RUNNING
                                        for r in reports[n:]))
    finally:
        h.destroy()


def test_lockstep_status_does_not_depend_on_the_wall_clock(context):
    """A plant that is late does not change the controller's status (which is recorded).

    The wait shows only on /lockstep/report, naming the plant.
    """
    from stewart_interfaces.msg import LockstepReport
    from stewart_ros.topics import QOS_REPORT, TOPIC_LOCKSTEP_REPORT

    h = Harness(context, [Parameter('legstate_timeout_s', value=0.05),
                          Parameter('stall_warning_s', value=0.2)])
    reports = []
    h.node.create_subscription(LockstepReport, TOPIC_LOCKSTEP_REPORT, reports.append,
                               QOS_REPORT)
    try:
        h.send_demand(0)
        h.send_legs(0, _short_legs(h))
        assert h.spin_until(lambda: len(h.currents) == 1)
        # The statuses of step 0 (its periodic one) travel on their own writer: let them land.
        assert h.spin_until(lambda: h.status[-1].header.stamp.nanosec == 0
                            and len(h.status) >= 2)
        h.spin_until(lambda: False, limit_s=0.1)
        n_status = len(h.status)
        assert h.spin_until(lambda: any(r.state == LockstepReport.STATE_WAITING
                                        and r.peer == 'plant' for r in reports))
        assert len(h.status) == n_status and h.status[-1].legs_fresh
        h.send_demand(1)
        h.send_legs(1, _short_legs(h))
        assert h.spin_until(lambda: len(h.currents) == 2)
        assert list(h.currents[1].feedback_a) != list(h.currents[0].feedback_a)
    finally:
        h.destroy()
