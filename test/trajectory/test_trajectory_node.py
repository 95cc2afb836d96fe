"""In-process tests of the trajectory node: private context, a test node playing the plant."""
from __future__ import annotations

import math
from typing import Callable, List

import numpy as np
import pytest
from support.spin import spin_until
import rclpy
from builtin_interfaces.msg import Time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from stewart_ros import topics
from stewart_ros.convert import motion_from_msg, ns_from_stamp
from stewart_interfaces.msg import (LockstepReport, PlantStatus, PlatformMotion,
                                   TrajectoryStatus)
from stewart_model import default_platform
from stewart_model.errors import ParameterError
from stewart_sim.trajectory.profiles import make_profile
from stewart_sim.trajectory.node import TrajectoryNode

DT_NS = 1_000_000  # 1 ms ticks
# A short heave so a whole profile runs in a few hundred ticks.
SHORT_HEAVE = [Parameter('profile', value='heave_300mm'), Parameter('amplitude_m', value=0.1),
               Parameter('rise_s', value=0.05), Parameter('hold_s', value=0.02),
               Parameter('start_delay_s', value=0.01), Parameter('final_hold_s', value=0.02),
               Parameter('status_period_s', value=0.02),
               Parameter('velocity_limits', value=[10.0] * 6),
               Parameter('acceleration_limits', value=[1000.0] * 6),
               Parameter('lookahead_steps', value=0)]
SHORT_HEAVE_DURATION_S = 0.01 + 0.05 + 0.02 + 0.05 + 0.02
STATUS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Harness:
    """A test node that publishes /clock and records demands and statuses."""

    def __init__(self, ctx: Context, overrides: List[Parameter]) -> None:
        self.ctx = ctx
        # This test node stands in for the controller: a count gate (the default names it).
        gate = Parameter('wait_for_subscribers', value=['/platform/demand=1'])
        self.node = TrajectoryNode(context=ctx, parameter_overrides=[gate, *overrides])
        self.test = Node('trajectory_test', context=ctx)
        self.clock_pub = self.test.create_publisher(Clock, topics.TOPIC_CLOCK, topics.QOS_CLOCK)
        self.demands: List[PlatformMotion] = []
        self.statuses: List[TrajectoryStatus] = []
        self.test.create_subscription(PlatformMotion, topics.TOPIC_DEMAND, self.demands.append,
                                      topics.QOS_STREAM)
        self.test.create_subscription(TrajectoryStatus, topics.TOPIC_TRAJECTORY_STATUS,
                                      self.statuses.append, STATUS_QOS)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.test)

    def spin_until(self, cond: Callable[[], bool], timeout_s: float = 10.0) -> bool:
        return spin_until(self.executor, cond, timeout_s)

    def wait_matched(self) -> None:
        assert self.spin_until(lambda: self.clock_pub.get_subscription_count() >= 1
                               and self.node._demand_pub.get_subscription_count() >= 1
                               and len(self.statuses) >= 1), 'discovery did not complete'

    def tick(self, stamp_ns: int, expect_demand: bool = True) -> None:
        n = len(self.demands)
        self.clock_pub.publish(Clock(clock=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)))
        if expect_demand:
            assert self.spin_until(lambda: len(self.demands) > n, 5.0), f'no demand for {stamp_ns}'
        else:
            self.spin_until(lambda: False, 0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.test.destroy_node()


@pytest.fixture
def ctx():
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def harness(ctx, request):
    h = Harness(ctx, getattr(request, 'param', SHORT_HEAVE))
    yield h
    h.close()


def test_one_demand_per_tick_with_matching_stamps_then_done(harness):
    h = harness
    h.wait_matched()
    assert h.statuses[-1].state == TrajectoryStatus.STATE_WAITING
    assert h.statuses[-1].duration_s == pytest.approx(SHORT_HEAVE_DURATION_S)
    t0_ns = 5 * 10**9  # profile time is relative to the first tick
    n_ticks = int(round(SHORT_HEAVE_DURATION_S * 1e9 / DT_NS)) + 20
    stamps = [t0_ns + k * DT_NS for k in range(n_ticks)]
    for s in stamps:
        h.tick(s)
    got = [ns_from_stamp(m.header.stamp) for m in h.demands]
    assert got == stamps                                  # exactly one per tick, in order
    assert all(m.header.frame_id == topics.WORLD_FRAME for m in h.demands)
    # content equals the profile sampled at the tick's profile time
    prof = make_profile('heave_300mm', amplitude_m=0.1, rise_s=0.05, hold_s=0.02,
                        start_delay_s=0.01, final_hold_s=0.02)
    z0 = default_platform().neutral_height_m
    for k in (0, 15, 35, 70, 110, n_ticks - 1):
        pose, twist, accel = motion_from_msg(h.demands[k], z0)
        p_ref, t_ref, a_ref = prof.sample(min(k * DT_NS * 1e-9, prof.duration_s))
        np.testing.assert_allclose(pose, p_ref, atol=1e-12)
        np.testing.assert_allclose(twist, t_ref, atol=1e-12)
        np.testing.assert_allclose(accel, a_ref, atol=1e-12)
    assert max(motion_from_msg(m, z0)[0][2] for m in h.demands) == pytest.approx(0.1, abs=1e-9)
    # statuses: WAITING, RUNNING..., DONE (exactly once, at the end of the profile)
    h.spin_until(lambda: h.statuses[-1].state == TrajectoryStatus.STATE_DONE, 2.0)
    states = [s.state for s in h.statuses]
    assert states[0] == TrajectoryStatus.STATE_WAITING
    assert TrajectoryStatus.STATE_RUNNING in states
    assert states.count(TrajectoryStatus.STATE_DONE) == 1 and states[-1] == \
        TrajectoryStatus.STATE_DONE
    done = h.statuses[-1]
    assert done.elapsed_s == pytest.approx(SHORT_HEAVE_DURATION_S)
    assert ns_from_stamp(done.header.stamp) == t0_ns + int(round(SHORT_HEAVE_DURATION_S * 1e9))
    assert h.node.state == TrajectoryStatus.STATE_DONE
    # after DONE the final demand is held and still published (lockstep continues)
    h.tick(stamps[-1] + DT_NS)
    pose, twist, _ = motion_from_msg(h.demands[-1], z0)
    np.testing.assert_allclose(pose, 0.0, atol=1e-12)
    np.testing.assert_allclose(twist, 0.0, atol=1e-12)


def test_every_step_up_to_the_tick_once_and_repeats_ignored(harness):
    h = harness
    h.wait_matched()
    h.tick(0)
    h.tick(20 * DT_NS)          # a tick that skips steps: their demands are filled in
    assert h.spin_until(lambda: len(h.demands) == 21)
    h.tick(20 * DT_NS, expect_demand=False)   # a repeated tick: nothing new
    assert [ns_from_stamp(m.header.stamp) for m in h.demands] == [k * DT_NS for k in range(21)]
    h.tick(21 * DT_NS)
    assert ns_from_stamp(h.demands[-1].header.stamp) == 21 * DT_NS


@pytest.mark.parametrize('harness', [SHORT_HEAVE[:-1] + [
    Parameter('lookahead_steps', value=5), Parameter('end_time_s', value=0.008)]],
    indirect=True)
def test_lockstep_publishes_ahead_and_never_beyond_the_end(harness):
    """Look-ahead: the tick of step k brings the demands up to k + 5; none after end_time_s."""
    h = harness
    h.wait_matched()
    h.tick(0)
    assert h.spin_until(lambda: len(h.demands) == 6)
    h.tick(DT_NS)
    assert h.spin_until(lambda: len(h.demands) == 7)
    for k in range(2, 12):
        h.tick(k * DT_NS, expect_demand=False)
    h.spin_until(lambda: False, 0.2)
    stamps = [ns_from_stamp(m.header.stamp) for m in h.demands]
    assert stamps == [k * DT_NS for k in range(9)]         # steps 0..8, the end step is 8


def test_clock_going_back_restarts_the_profile(harness):
    h = harness
    h.wait_matched()
    h.tick(1_000 * DT_NS)
    h.tick(1_040 * DT_NS)
    assert h.spin_until(lambda: len(h.demands) == 41)
    z_mid = h.demands[-1].pose.position.z
    h.tick(0)                   # plant reset: new episode, profile time 0 again
    h.tick(40 * DT_NS)
    assert h.spin_until(lambda: len(h.demands) == 82)
    assert h.demands[-1].pose.position.z == z_mid
    assert h.demands[41].pose.position.z == h.demands[0].pose.position.z
    assert ns_from_stamp(h.demands[41].header.stamp) == 0


@pytest.mark.parametrize('harness', [[Parameter('profile', value='heave_300mm'),
                                      Parameter('amplitude_m', value=0.8)]], indirect=True)
def test_out_of_workspace_profile_is_refused_and_streams_nothing(harness):
    h = harness
    assert h.spin_until(lambda: len(h.statuses) >= 1
                        and h.clock_pub.get_subscription_count() >= 0)
    st = h.statuses[-1]
    assert st.state == TrajectoryStatus.STATE_REFUSED
    assert st.profile == 'heave_300mm'
    assert 'leaves the workspace at t = ' in st.message and 'leg_' in st.message
    assert h.node.state == TrajectoryStatus.STATE_REFUSED
    # wait until the demand topic is matched, so that a demand would have arrived
    assert h.spin_until(lambda: h.node._demand_pub.get_subscription_count() >= 1)
    assert h.node.io.profile is None
    for k in range(5):
        h.tick(k * DT_NS, expect_demand=False)
    assert h.demands == []


def test_realtime_mode_publishes_on_a_timer(ctx):
    over = SHORT_HEAVE + [Parameter('timing_mode', value='realtime'),
                          Parameter('publish_rate_hz', value=200.0)]
    h = Harness(ctx, over)
    try:
        assert h.node.config.timing_mode == 'realtime'
        assert h.spin_until(lambda: len(h.demands) >= 5, 10.0)
        stamps = [ns_from_stamp(m.header.stamp) for m in h.demands]
        assert all(b > a for a, b in zip(stamps, stamps[1:]))
    finally:
        h.close()



@pytest.mark.parametrize('rate_hz, every', [(1000.0, 1), (500.0, 2)])
def test_realtime_on_sim_time_answers_the_clock_ticks_at_its_rate(ctx, rate_hz, every):
    """On sim time the first tick, then each first at a multiple of the period, gets a demand.

    A sim-time timer fired off the ROS time a callback later and missed ticks (785 of 1000 a
    second at 1 kHz on this machine); the trajectory now answers the ticks themselves.
    """
    over = SHORT_HEAVE + [Parameter('timing_mode', value='realtime'),
                          Parameter('use_sim_time', value=True),
                          Parameter('publish_rate_hz', value=rate_hz)]
    h = Harness(ctx, over)
    try:
        h.wait_matched()
        assert h.spin_until(lambda: h.node._gate.is_open, 10.0)
        ticks = [k * 1_000_000 for k in range(1, 21)]
        answered = [t for t in ticks if t == ticks[0] or t % (every * 1_000_000) == 0]
        for stamp in ticks:
            h.tick(stamp, expect_demand=stamp in answered)
        h.spin_until(lambda: False, 0.2)
        assert [ns_from_stamp(m.header.stamp) for m in h.demands] == answered
    finally:
        h.close()


def test_realtime_demands_from_blocks_are_the_profiles_samples() -> None:
    """Realtime demands on the step grid come from blocks; they are the profile's samples.

    Ticks across three 100-step blocks, one off the grid (sampled alone), and a clock that
    goes back (a new episode: its blocks start again) -- each demand decoded is the profile
    sampled at its time, to 1e-12.
    """
    from stewart_ros import wire
    from stewart_sim.trajectory.node import PARAMETERS, make_trajectory_io, trajectory_config

    cfg = trajectory_config({**{p.name: p.default for p in PARAMETERS},
                             'timing_mode': 'realtime'})
    io = make_trajectory_io(cfg, lambda *a: None)
    z0 = default_platform().neutral_height_m
    t0_ns = 5 * DT_NS
    stamps = [t0_ns + k * DT_NS for k in range(0, 330, 7)] + [t0_ns + 1234567]
    stamps += [t0_ns + k * DT_NS for k in (0, 150, 151)]            # back: a new episode
    for stamp in stamps:
        data = dict(io.on_realtime_time(stamp))[topics.TOPIC_DEMAND]
        got = wire.decode_motion(data, z0)
        t_s = min((stamp - t0_ns) * 1e-9, io.profile.duration_s)
        pose, twist, accel = io.profile.sample(t_s)
        assert got.stamp_ns == stamp
        np.testing.assert_allclose(got.pose, pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.twist, twist, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.accel, accel, rtol=0, atol=1e-12)

def test_realtime_run_ends_when_the_plant_finishes_without_the_last_tick(ctx):
    """The plant's FINISHED status ends a realtime run whose end-time tick never came.

    rclpy takes /clock best effort: the plant's last tick (its end time) may be lost, and the
    trajectory used to wait for it for ever (a fault test on the loaded machine saw it: the
    plant finished, the trajectory's report stayed RUNNING).
    """
    end_s = 10.0
    over = SHORT_HEAVE + [Parameter('timing_mode', value='realtime'),
                          Parameter('use_sim_time', value=True),
                          Parameter('end_time_s', value=end_s)]
    h = Harness(ctx, over)
    status_pub = h.test.create_publisher(PlantStatus, topics.TOPIC_PLANT_STATUS,
                                         topics.QOS_STATUS)
    try:
        h.wait_matched()
        assert h.spin_until(lambda: h.node._gate.is_open, 10.0)
        for k in range(1, 60):                   # ticks far below the end time
            h.tick(k * DT_NS, expect_demand=False)
            if len(h.demands) >= 5:
                break
        assert len(h.demands) >= 5, 'the realtime timer published no demands on sim time'
        h.spin_until(lambda: False, 0.2)
        assert h.node.reporter.state != LockstepReport.STATE_FINISHED   # no end yet
        status_pub.publish(PlantStatus(mode=PlantStatus.MODE_FINISHED))
        assert h.spin_until(lambda: h.node.reporter.state == LockstepReport.STATE_FINISHED,
                            10.0), 'the plant finished, the trajectory did not'
        assert 'plant finished' in h.node.reporter.message
        # its last demand is the end time's, the profile's final pose
        assert h.spin_until(lambda: ns_from_stamp(h.demands[-1].header.stamp)
                            == int(end_s * 1e9), 5.0)
        final = make_profile('heave_300mm', **{'amplitude_m': 0.1, 'rise_s': 0.05,
                                               'hold_s': 0.02, 'start_delay_s': 0.01,
                                               'final_hold_s': 0.02}).final_pose
        pose, _, _ = motion_from_msg(h.demands[-1], default_platform().neutral_height_m)
        np.testing.assert_allclose(pose, final, atol=1e-12)
    finally:
        h.close()


def test_unknown_profile_name_lists_the_valid_ones(ctx):
    with pytest.raises(ParameterError, match="'heave_300mm', 'roll_13deg', 'sine', 'waypoints'"):
        TrajectoryNode(context=ctx, parameter_overrides=[Parameter('profile', value='bogus')])


@pytest.mark.parametrize('overrides,match', [
    ([Parameter('timing_mode', value='fast')], "timing_mode.*'lockstep', 'realtime'"),
    ([Parameter('limit_policy', value='clip')], "limit_policy.*'scale', 'refuse'"),
    ([Parameter('velocity_limits', value=[1.0, 2.0])], 'velocity_limits: expected 6'),
    ([Parameter('profile', value='sine'), Parameter('dof', value='heave')], 'dof'),
    ([Parameter('profile', value='sine'), Parameter('components_dof', value=['z', 'roll']),
      Parameter('components_amplitude', value=[0.01]),
      Parameter('components_frequency_hz', value=[0.5, 0.5])], 'components_amplitude'),
    ([Parameter('profile', value='waypoints')], 'waypoint_file'),
])
def test_bad_parameters_are_rejected_at_start(ctx, overrides, match):
    with pytest.raises(ParameterError, match=match):
        TrajectoryNode(context=ctx, parameter_overrides=overrides)


def test_out_of_range_parameter_is_rejected_naming_it(ctx):
    with pytest.raises(ParameterError, match=r'start_delay_s: -1.0 is out of range; valid: \[0, '):
        TrajectoryNode(context=ctx, parameter_overrides=[Parameter('start_delay_s', value=-1.0)])


def test_parameters_cannot_change_at_runtime(ctx):
    node = TrajectoryNode(context=ctx, parameter_overrides=SHORT_HEAVE)
    try:
        result = node.set_parameters([Parameter('amplitude_m', value=0.2)])[0]
        assert not result.successful
        assert node.get_parameter('amplitude_m').value == 0.1
        desc = node.describe_parameter('amplitude_m')
        assert desc.read_only and '[m]' in desc.description
    finally:
        node.destroy_node()


def test_sum_of_sines_from_parameters(ctx):
    over = [Parameter('profile', value='sine'),
            Parameter('components_dof', value=['z', 'roll']),
            Parameter('components_amplitude', value=[0.02, math.radians(3.0)]),
            Parameter('components_frequency_hz', value=[1.0, 0.5]),
            Parameter('cycles', value=3.0)]
    node = TrajectoryNode(context=ctx, parameter_overrides=over)
    try:
        assert node.state == TrajectoryStatus.STATE_WAITING
        assert node.profile.motion_duration_s == pytest.approx(6.0)  # 3 cycles of 0.5 Hz
        comps = node.profile.motion.components
        assert [c.dof for c in comps] == [2, 3]
    finally:
        node.destroy_node()


@pytest.mark.parametrize('harness', [SHORT_HEAVE[:-1] + [
    Parameter('lookahead_steps', value=20), Parameter('demand_blocks', value=True)]],
    indirect=True)
def test_demand_blocks_come_every_few_ticks_and_always_cover_the_next_tick(harness):
    """Blocks hold about half the look-ahead; the controller never lacks the next tick's step.

    A tick every 10 steps, look-ahead 20: each block is sent once the controller would have
    fewer than 10 steps beyond the tick (trajectory.adapter.demand_block_due), so every other
    tick sends one; every demand is in exactly one block, in order.
    """
    from stewart_interfaces.msg import MessageBlock
    from stewart_ros.blocks import decode_block
    from stewart_sim.trajectory.adapter import demand_block_due

    h = harness
    blocks: list = []
    sub = h.test.create_subscription(MessageBlock, topics.TOPIC_DEMAND_BLOCKS,
                                     lambda data: blocks.append(decode_block(data)),
                                     topics.QOS_BLOCKS, raw=True)
    h.wait_matched()
    assert h.spin_until(lambda: h.node._pubs[topics.TOPIC_DEMAND_BLOCKS]
                        .get_subscription_count() >= 1)

    def reach() -> int:
        stamps = [ns_from_stamp(_motion(d).header.stamp) for b in blocks for _, d in b.messages]
        return max(stamps, default=-DT_NS) // DT_NS

    for k in range(0, 110, 10):
        h.tick(k * DT_NS)
        assert h.spin_until(lambda: reach() >= k + 10, 5.0), f'tick {k}: blocks reach {reach()}'
    h.spin_until(lambda: False, 0.1)
    assert len(blocks) == 6                                 # ticks 0, 20, ..., 100
    stamps = [ns_from_stamp(_motion(d).header.stamp) for b in blocks for _, d in b.messages]
    assert stamps == [j * DT_NS for j in range(0, 121)]
    assert [b.sequence for b in blocks] == list(range(6))
    # The rule itself: at once before a second tick, held while half the look-ahead remains.
    assert demand_block_due(-1, 0, 20, 0) and demand_block_due(20, 20, 20, 10)
    assert not demand_block_due(30, 20, 20, 10) and demand_block_due(29, 20, 20, 10)
    assert demand_block_due(44, 20, 50, 10) and not demand_block_due(45, 20, 50, 10)
    h.test.destroy_subscription(sub)


def _motion(data: bytes) -> PlatformMotion:
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, PlatformMotion)
