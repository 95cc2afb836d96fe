"""The standard command inputs' path law and adapter, without a node (issue #23, item 5).

* :func:`double_s`: the jerk-limited rest-to-rest profile holds its velocity, acceleration and
  jerk limits, reaches 1 at rest, is continuous, and is time-optimal in each of its three cases
  (checked against the closed-form minimum times).
* :func:`point_to_point`: every DOF within its own limits, all arrive together at the goal.
* :func:`spline`: through its points with the derivatives given (linear, cubic, quintic).
* :class:`CommandIO`: a set-point out of the workspace is refused (status says so, nothing
  changes), one inside is demanded step by step from the first unpublished step; a demand
  published is never changed by a later command; a set-point while moving re-plans from the
  moving state, continuously and within the limits.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from stewart_interfaces.msg import TrajectoryStatus
from stewart_model import default_platform
from stewart_ros import wire
from stewart_ros.topics import TOPIC_DEMAND
from stewart_ros.names import TOPIC_COMMAND_STATUS
from stewart_sim.command.adapter import CommandIO, CommandIOConfig
from stewart_sim.command.path import (PathLimits, PathRefusedError, check_segment, double_s,
                                      point_to_point, spline, stop)

LIMITS = PathLimits((0.2, 0.2, 0.3, 0.4, 0.4, 0.4), (1.0, 1.0, 1.5, 2.0, 2.0, 2.0),
                    (5.0, 5.0, 8.0, 10.0, 10.0, 10.0))
limit = st.floats(min_value=0.05, max_value=50.0)
PLATFORM = default_platform()


def _dense(profile, n: int = 100_001):  # noqa: ANN001, ANN202
    t = np.linspace(-0.01, profile.duration_s + 0.01, n)
    return t, profile.sample(t)


@settings(max_examples=60, deadline=None)
@given(limit, limit, limit)
@example(2.0, 8.0, 28.965292045949614)   # s rounded to 1 + 1.1e-15 just before the end (CI)
def test_double_s_holds_its_limits_and_arrives_at_rest(v: float, a: float, j: float) -> None:
    p = double_s(v, a, j)
    t, (s, ds, dds, ddds) = _dense(p)
    tol = 1e-9
    assert np.all(ds <= v * (1 + tol)) and np.all(ds >= -tol)
    assert np.all(np.abs(dds) <= a * (1 + tol)) and np.all(np.abs(ddds) <= j * (1 + tol))
    assert s[0] == 0.0 and s[-1] == 1.0 and ds[-1] == 0.0 and dds[-1] == 0.0
    # Continuous: the analytic end of the last phase is 1 at rest (no jump at duration_s).
    end = p.sample(np.array([p.duration_s * (1 - 1e-12)]))
    assert abs(end[0][0] - 1.0) < 1e-9 and abs(end[1][0]) < 1e-6
    assert np.all(np.diff(s) >= -1e-15) and np.all((s >= 0.0) & (s <= 1.0))
    # Velocity from s is the integral of s' (the phases are integrated correctly).
    integral = np.concatenate([[0.0], np.cumsum((ds[1:] + ds[:-1]) / 2 * np.diff(t))])
    assert abs(integral[-1] - 1.0) < 1e-4


@pytest.mark.parametrize('v, a, j, expected_s', [
    (0.5, 2.0, 10.0, 1 / 0.5 + 0.5 / 2.0 + 2.0 / 10.0),   # cruise: T = D/v + v/a + a/j
    (10.0, 1.0, 10.0, None),                               # a reached, v not
    (10.0, 10.0, 1.0, 2 * 2 * (1 / 2) ** (1 / 3)),         # neither: T = 4 (D / 2j)^(1/3)
])
def test_double_s_is_time_optimal(v: float, a: float, j: float, expected_s) -> None:  # noqa: ANN001
    if expected_s is None:
        tj = a / j
        expected_s = 2 * 0.5 * (tj + math.sqrt(tj * tj + 4 / a))
    assert double_s(v, a, j).duration_s == pytest.approx(expected_s, rel=1e-12)


def test_point_to_point_holds_every_dofs_limits_and_arrives_together() -> None:
    start = np.zeros(6)
    goal = np.array([0.05, -0.02, 0.15, 0.05, 0.0, -0.1])
    seg = point_to_point(start, goal, 1.0, LIMITS)
    t = np.linspace(0.5, seg.end_s + 0.5, 20001)
    pose, rate, acc = seg.pose_derivatives(t)
    assert np.all(np.abs(rate) <= np.array(LIMITS.velocity) * (1 + 1e-9))
    assert np.all(np.abs(acc) <= np.array(LIMITS.acceleration) * (1 + 1e-9))
    jerk = np.diff(acc, axis=0) / np.diff(t)[:, None]
    assert np.all(np.abs(jerk) <= np.array(LIMITS.jerk) * (1 + 1e-6))
    after = pose[t >= seg.end_s]
    np.testing.assert_array_equal(after, np.broadcast_to(goal, after.shape))
    np.testing.assert_array_equal(pose[t <= 1.0], 0.0)
    # The binding DOF reaches one of its limits; all DOFs move along one line.
    ratio = np.max(np.abs(rate), axis=0)[goal != 0] / np.abs(goal[goal != 0])
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)
    assert np.any(np.isclose(np.max(np.abs(rate), axis=0), LIMITS.velocity, rtol=1e-6)
                  | np.isclose(np.max(np.abs(acc), axis=0), LIMITS.acceleration, rtol=1e-3))
    check_segment(PLATFORM, seg, LIMITS)


@pytest.mark.parametrize('order', [1, 2, 3])
def test_spline_passes_its_points_with_their_derivatives(order: int) -> None:
    rng = np.random.default_rng(3)
    knots = np.array([0.0, 0.4, 1.1, 1.5])
    poses, rates, accels = (rng.normal(size=(4, 6)) * 0.01 for _ in range(3))
    seg = spline(knots, poses, rates if order > 1 else None, accels if order > 2 else None)
    for k, t in enumerate(knots[:-1]):
        p, r, a = seg.pose_derivatives(np.array([t + 1e-12]))
        np.testing.assert_allclose(p[0], poses[k], atol=1e-9)
        if order > 1:
            np.testing.assert_allclose(r[0], rates[k], atol=1e-6)
        if order > 2:
            np.testing.assert_allclose(a[0], accels[k], atol=1e-6)
    np.testing.assert_allclose(seg.end_pose, poses[-1], atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12))
def test_a_stop_brings_each_dof_to_rest_within_its_limits(unit: list) -> None:
    """:func:`stop` from any state a valid plan can be in: rest at its end, limits held.

    Judged from dense samples, independently of the closed form: the pose's finite
    differences are the rate and the acceleration returned (the phases integrate), rate and
    acceleration are 0 from the end on, |acceleration| <= A, the finite-difference jerk <= J,
    and once moving the way it stops the rate does not cross back through 0 (a stop, not a
    reversal).
    """
    v_lim, a_lim, j_lim = (np.asarray(x) for x in (LIMITS.velocity, LIMITS.acceleration,
                                                   LIMITS.jerk))
    u = np.asarray(unit)
    a0 = u[6:] * a_lim
    # A rate the plan under way can have with that acceleration (it reaches |v| <= V with
    # the jerk limit): |v0| + a0^2/(2J) <= V.
    v0 = u[:6] * np.clip(v_lim - a0 ** 2 / (2 * j_lim), 0.0, None)
    seg = stop(np.zeros(6), v0, a0, 0.5, LIMITS)
    dt = 1e-5
    t = np.arange(0.5, seg.end_s + 0.01, dt)
    pose, rate, acc = seg.pose_derivatives(t)
    np.testing.assert_allclose(np.gradient(pose, dt, axis=0)[1:-1], rate[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(rate, dt, axis=0)[1:-1], acc[1:-1],
                               atol=float(j_lim.max()) * 2 * dt)
    # The start state (to rounding: a DOF whose stop is shorter than the time's resolution,
    # e.g. from a0 = 1e-257, is at rest from the start).
    np.testing.assert_allclose(pose[0], np.zeros(6), rtol=0, atol=1e-15)
    np.testing.assert_allclose(rate[0], v0, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(acc[0], a0, rtol=1e-15, atol=1e-15)
    after = t >= seg.end_s
    assert np.all(rate[after] == 0.0) and np.all(acc[after] == 0.0)
    np.testing.assert_allclose(pose[after], np.broadcast_to(seg.end_pose, pose[after].shape))
    np.testing.assert_allclose(pose[-1], seg.end_pose, atol=1e-12)
    # No jump anywhere, the end included: the finite differences above and the jerk here.
    assert np.all(np.abs(acc) <= a_lim * (1 + 1e-9))
    assert np.all(np.abs(np.diff(acc, axis=0)) / dt <= j_lim * (1 + 1e-6))
    # Once moving the way it stops, the rate does not cross back through 0.
    for i in range(6):
        moving_on = np.sign(v0[i] + a0[i] * abs(a0[i]) / (2 * j_lim[i])) * rate[:, i]
        first = int(np.argmax(moving_on >= 0.0))
        assert np.all(moving_on[first:] >= -1e-9), (i, v0[i], a0[i])


def _io(end_step: int = 0) -> CommandIO:
    logs: list[tuple[str, str]] = []
    io = CommandIO(PLATFORM, CommandIOConfig(
        dt_ns=1_000_000, lookahead_steps=50, end_step=end_step, limits=LIMITS),
        lambda level, text: logs.append((level, text)))
    io.logs = logs   # type: ignore[attr-defined]
    return io


def _status(outputs) -> TrajectoryStatus:  # noqa: ANN001
    from rclpy.serialization import deserialize_message

    data = [d for topic, d in outputs if topic == TOPIC_COMMAND_STATUS][-1]
    return deserialize_message(data, TrajectoryStatus)


def _demands(outputs) -> list:  # noqa: ANN001
    return [wire.decode_motion(d, PLATFORM.neutral_height_m) for topic, d in outputs
            if topic == TOPIC_DEMAND]


def test_a_set_point_out_of_the_workspace_is_refused_and_changes_nothing() -> None:
    io = _io()
    before = _demands(io.on_tick(0))
    assert not io.set_point([0.0, 0.0, 0.6, 0.0, 0.0, 0.0])          # 600 mm heave: no stroke
    status = _status(io.command_outcome())
    assert status.state == TrajectoryStatus.STATE_REFUSED
    assert 'workspace' in status.message and 'leg' in status.message
    assert io.logs[-1][0] == 'error' and io.segments == []
    after = _demands(io.on_tick(1_000_000))
    assert all(np.array_equal(d.pose, np.zeros(6)) for d in before + after)
    assert io.set_point([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])             # inside: accepted
    assert _status(io.command_outcome()).state != TrajectoryStatus.STATE_REFUSED


def test_a_set_point_moves_from_the_first_unpublished_step_to_the_goal() -> None:
    io = _io(end_step=4000)
    first = _demands(io.on_tick(0))                 # steps 0..50 published: neutral
    goal = np.array([0.0, 0.0, 0.1, 0.03, 0.0, 0.0])
    assert io.set_point(goal)
    seg = io.segments[-1]
    assert seg.start_s == pytest.approx(51e-3)
    demands = list(first)
    for k in range(1, 4001):
        demands += _demands(io.on_tick(k * 1_000_000))
    assert [d.stamp_ns for d in demands] == [k * 1_000_000 for k in range(4001)]
    assert all(np.array_equal(d.pose, np.zeros(6)) for d in demands[:52])
    np.testing.assert_allclose(demands[-1].pose, goal, atol=1e-12)
    assert io.finished and io.state == TrajectoryStatus.STATE_DONE
    z = np.array([d.pose[2] for d in demands])
    vz = np.array([d.twist[2] for d in demands])
    assert np.max(np.abs(vz)) <= LIMITS.velocity[2] * (1 + 1e-9)
    assert np.max(np.abs(np.diff(z))) <= LIMITS.velocity[2] * 1e-3 * (1 + 1e-9)


def _run_to(io: CommandIO, first_step: int, last_step: int) -> list:
    demands = []
    for k in range(first_step, last_step + 1):
        demands += _demands(io.on_tick(k * 1_000_000))
    return demands


def test_a_set_point_while_moving_replans_from_the_moving_state() -> None:
    """The newer set-point supersedes the move under way, continuously and within the limits.

    Judged on the published demands, independently of the planner: the stamps on the grid,
    no jump in pose, rate or acceleration at the hand-over (bounded by the jerk limit over one
    step), every DOF's velocity, acceleration and jerk (finite differences of the demanded
    poses) within its limit, at rest at the new goal, and the superseded goal never reached
    (stopped on the way, not queued behind the move under way).
    """
    io = _io(end_step=6000)
    demands = _demands(io.on_tick(0))
    assert io.set_point([0.05, 0.0, 0.2, 0.0, 0.03, 0.0])
    queued_end_s = io.segments[-1].end_s            # where a queued plan would start
    demands += _run_to(io, 1, 300)                  # 0.3 s: moving up
    assert demands[-1].twist[2] > 0.05
    goal = np.array([-0.02, 0.01, 0.02, 0.01, 0.0, 0.0])
    assert io.set_point(goal)
    braking, move = io.segments[-2:]
    assert braking.start_s == pytest.approx(351e-3)      # the first unpublished step
    assert move.start_s == braking.end_s
    demands += _run_to(io, 301, 6000)
    assert [d.stamp_ns for d in demands] == [k * 1_000_000 for k in range(6001)]
    pose = np.array([d.pose for d in demands])
    dt = 1e-3
    np.testing.assert_allclose(pose[-1], goal, atol=1e-12)
    # Stopped on the way (short of the superseded goal's z = 0.2 m), turned back before the
    # move under way would have ended.
    z_peak = int(np.argmax(pose[:, 2]))
    assert pose[z_peak, 2] < 0.15 and z_peak * dt < queued_end_s - 0.1
    assert io.finished and io.state == TrajectoryStatus.STATE_DONE
    vel = np.diff(pose, axis=0) / dt
    acc = np.diff(vel, axis=0) / dt
    jerk = np.diff(acc, axis=0) / dt
    v_lim, a_lim, j_lim = (np.asarray(x) for x in (LIMITS.velocity, LIMITS.acceleration,
                                                   LIMITS.jerk))
    # Finite differences of a smooth demand: within the limits up to O(dt) of the next order.
    assert np.all(np.abs(vel) <= v_lim * (1 + 1e-3) + a_lim * dt)
    assert np.all(np.abs(acc) <= a_lim * (1 + 1e-3) + j_lim * dt)
    assert np.all(np.abs(jerk) <= j_lim * 1.02)


def test_a_second_set_point_before_the_first_starts_replaces_it() -> None:
    io = _io()
    io.on_tick(0)
    assert io.set_point([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    assert io.set_point([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])   # same first free step: replaces
    assert len(io.segments) == 1
    np.testing.assert_array_equal(io.segments[-1].goal_pose, [0, 0, 0.05, 0, 0, 0])
    np.testing.assert_array_equal(io.segments[-1].start_pose, np.zeros(6))


def test_realtime_demands_follow_the_clock_and_an_early_set_point_starts_with_the_run() -> None:
    """Realtime: an early set-point starts with the first demand, as a profile does.

    Not at 0, which would make the first demand jump into the move.
    """
    io = CommandIO(PLATFORM, CommandIOConfig(dt_ns=1_000_000, lookahead_steps=0, end_step=0,
                                             limits=LIMITS, realtime=True), lambda *a: None)
    goal = np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    assert io.set_point(goal)
    rest_to_rest_s = io.segments[-1].end_s
    t0_ns = 2_345_678_900                               # the plant's clock when the gate opened
    stamps = t0_ns + np.arange(0, 3_000_000_000, 1_234_567)
    demands = []
    for ns in stamps.tolist():
        demands += _demands(io.on_realtime_time(ns))
    assert [d.stamp_ns for d in demands] == stamps.tolist()
    assert np.all(np.abs(demands[0].pose) < 1e-9)       # at rest at the start
    seg = io.segments[-1]
    assert seg.start_s == pytest.approx(t0_ns // 1_000_000 * 1e-3)
    assert seg.end_s - seg.start_s == pytest.approx(rest_to_rest_s)
    np.testing.assert_allclose(demands[-1].pose, goal, atol=1e-12)
    assert io.state == TrajectoryStatus.STATE_DONE
    # A set-point during the run takes effect from the step after the newest demand.
    assert io.set_point(np.zeros(6))
    assert io.segments[-1].start_s == pytest.approx((stamps[-1] // 1_000_000 + 1) * 1e-3)


def test_check_segment_refuses_a_limit_breaking_trajectory() -> None:
    seg = spline([0.0, 0.1], np.vstack([np.zeros(6), [0, 0, 0.1, 0, 0, 0]]))   # 1 m/s heave
    with pytest.raises(PathRefusedError, match='z velocity'):
        check_segment(PLATFORM, seg, LIMITS)


def _trajectory_msg(points, velocities: bool):  # noqa: ANN001, ANN202
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Transform, Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    from stewart_model import quaternion_from_rpy

    msg = MultiDOFJointTrajectory()
    msg.joint_names = ['platform']
    for t_s, pose in points:
        pt = MultiDOFJointTrajectoryPoint()
        tf = Transform()
        tf.translation.x, tf.translation.y = float(pose[0]), float(pose[1])
        tf.translation.z = float(pose[2]) + PLATFORM.neutral_height_m
        q = quaternion_from_rpy(np.asarray(pose[3:6], dtype=float))
        tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = (float(v) for v in q)
        pt.transforms = [tf]
        if velocities:
            pt.velocities = [Twist()]                 # at rest at each point
        pt.time_from_start = Duration(sec=int(t_s), nanosec=int(round((t_s % 1) * 1e9)))
        msg.points.append(pt)
    return msg


def test_a_multi_dof_trajectory_is_followed_through_its_points() -> None:
    from stewart_sim.command.node import trajectory_arrays

    a = np.array([0.0, 0.0, 0.05, 0.0, 0.02, 0.0])
    b = np.array([0.01, 0.0, 0.08, 0.0, 0.0, 0.03])
    times, poses, rates, accels = trajectory_arrays(
        _trajectory_msg([(1.0, a), (2.5, b)], velocities=True), PLATFORM.neutral_height_m)
    np.testing.assert_allclose(poses, [a, b], atol=1e-12)
    np.testing.assert_array_equal(times, [1.0, 2.5])
    assert rates is not None and accels is None and not rates.any()
    io = _io(end_step=3000)
    io.on_tick(0)
    assert io.trajectory(times, poses, rates, accels)
    demands = []
    for k in range(1, 3001):
        demands += _demands(io.on_tick(k * 1_000_000))
    by_step = {d.stamp_ns // 1_000_000: d for d in demands}
    start = 51                                          # the first step not yet published
    np.testing.assert_allclose(by_step[start + 1000].pose, a, atol=1e-9)
    np.testing.assert_allclose(by_step[start + 2500].pose, b, atol=1e-9)
    np.testing.assert_allclose(by_step[3000].pose, b, atol=1e-12)


def test_a_trajectory_too_fast_for_the_limits_is_refused() -> None:
    from stewart_sim.command.node import trajectory_arrays

    goal = np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    args = trajectory_arrays(_trajectory_msg([(0.05, goal)], velocities=False),
                             PLATFORM.neutral_height_m)
    io = _io()
    io.on_tick(0)
    assert not io.trajectory(*args)
    status = _status(io.command_outcome())
    assert status.state == TrajectoryStatus.STATE_REFUSED and 'z velocity' in status.message
    assert io.segments == []
