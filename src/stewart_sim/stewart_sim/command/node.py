"""Command node: the platform driven by ``geometry_msgs`` and ``trajectory_msgs``, no suite types.

It takes the trajectory node's place (start it instead of ``trajectory``; the plant's start
gate then names it: ``wait_for_subscribers: ['/legs/state=controller', '/clock=command']``)
and speaks the same lockstep protocol: on each ``/clock`` tick the demands up to
``lookahead_steps`` ahead on ``/platform/demand``, its start gate (the controller subscribed),
``/lockstep/report``, a second publisher of ``/platform/demand`` or ``/clock`` is a conflict.
What it demands (:class:`stewart_sim.command.adapter.CommandIO`): the neutral pose until a
command arrives, then

* ``/platform/goal_pose`` (``geometry_msgs/PoseStamped``, frame ``world`` or empty; position of
  the platform point p, z absolute as in ``PlatformMotion``): a time-optimal jerk-limited
  straight move there, within ``velocity_limits``, ``acceleration_limits``, ``jerk_limits``;
  one that arrives while the platform moves supersedes the move under way (a jerk-limited
  stop, then the move);
* ``/platform/trajectory`` (``trajectory_msgs/MultiDOFJointTrajectory``, one joint, e.g.
  ``platform``; each point's first transform the pose, optional velocities and accelerations
  in the world frame): interpolated through its points from the header stamp (0: at once).

A command out of the workspace (a leg past its stroke less ``workspace_margin_m``) or over a
limit is refused: ``/command/status`` (``stewart_interfaces/TrajectoryStatus``, state REFUSED)
says why, the platform stays on its course.

``timing_mode``: ``lockstep`` (default) as above; ``realtime`` as the trajectory node's: with
``use_sim_time:=true`` the realtime plant's ``/clock`` ticks, at ``publish_rate_hz``, each
publish the demand at that time (without it a wall timer does), after the start gate (and,
with ``wait_for_plant_running``, a running plant); a command takes effect from the next step,
one sent before the first demand from the first (:class:`stewart_ros.lockstep.RealtimeFollower`).
"""
from __future__ import annotations

import stewart_ros.startup  # noqa: F401 - first: a stop while importing is a clean exit

import sys
from typing import Any, List, Optional, Tuple

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory

from stewart_interfaces.msg import LockstepReport, PlatformMotion, TrajectoryStatus
from stewart_model import (accel_to_pose_accels, angular_velocity_to_euler_rates, build_platform,
                           default_params_path, load_params)
from stewart_ros import topics, wire
from stewart_ros.lockstep import (REPORT_PERIOD_S, ClockFollower, ConflictWatch, LockstepReporter,
                                  RealtimeFollower, StartGate, conflict_grace_s,
                                  parse_subscriber_counts, publish_outputs)
from stewart_ros.node import log_to, run_node
from stewart_ros.params import Param, declare_parameters
from stewart_ros.realtime import make_process_realtime
from stewart_ros.topics import (LOOKAHEAD_STEPS, TOPIC_COMMAND_STATUS, TOPIC_GOAL_POSE,
                                TOPIC_TRAJECTORY_COMMAND, endpoint_name)
from stewart_sim.command.adapter import CommandIO, CommandIOConfig
from stewart_sim.command.path import PathLimits
from stewart_sim.trajectory.profiles import DEFAULT_ACCELERATION_LIMITS, DEFAULT_VELOCITY_LIMITS

__all__ = ['PARAMETERS', 'CommandNode', 'pose_of', 'trajectory_arrays', 'main']

NODE_NAME = 'command'
_BIG = 1.0e9

PARAMETERS = (
    Param('params_file', '', '', 'platform parameter YAML for the workspace check; empty = the '
          'stewart_model default'),
    Param('velocity_limits', list(DEFAULT_VELOCITY_LIMITS), 'm/s, rad/s', 'per-DOF limits of a '
          'move (x, y, z, roll, pitch, yaw)', 1e-9, _BIG, length=6),
    Param('acceleration_limits', list(DEFAULT_ACCELERATION_LIMITS), 'm/s^2, rad/s^2',
          'per-DOF acceleration limits', 1e-9, _BIG, length=6),
    Param('jerk_limits', [5.0, 5.0, 5.0, 5.0, 5.0, 5.0], 'm/s^3, rad/s^3', 'per-DOF jerk '
          'limits of a set-point move', 1e-9, _BIG, length=6),
    Param('workspace_margin_m', 0.0, 'm', 'required clearance from each stroke end', 0.0, 1.0),
    Param('check_rate_hz', 1000.0, 'Hz', 'sampling rate of a command\'s checks', 1.0, 1e6),
    Param('step_rate_hz', 0.0, 'Hz', 'the plant step rate (demands are stamped k / '
          'step_rate_hz); 0 = the platform file control.rate_hz', 0.0, 1e5),
    Param('lookahead_steps', LOOKAHEAD_STEPS, '1', 'publish demands this many steps ahead of '
          '/clock: a command takes effect after them', 0, LOOKAHEAD_STEPS),
    Param('end_time_s', 0.0, 's', 'no demand after this simulated time; 0 = no end', 0.0, 1e7),
    Param('wait_for_subscribers', ['/platform/demand=controller'], '1', "start gate: "
          "'/topic=node+node' (or '/topic=N' subscribers) entries", kind='str[]'),
    Param('stall_warning_s', 2.0, 's', 'report a wait for /clock longer than this (wall clock; '
          'reporting only)', 0.01, 3600.0),
    Param('timing_mode', 'lockstep', '', 'lockstep: demands for the /clock steps, published '
          'ahead; realtime: on the /clock ticks (use_sim_time) or a wall timer',
          choices=('lockstep', 'realtime')),
    Param('publish_rate_hz', 1000.0, 'Hz', 'realtime: demand rate', 1e-3, 1e5),
    Param('wait_for_plant_running', False, '', 'realtime start gate: also wait until '
          '/plant/status says running'),
    Param('realtime_priority', 0, '1', 'realtime: SCHED_FIFO priority (1-99) of the node\'s '
          'threads, memory locked (stewart_ros.realtime); 0 = normal scheduling', 0, 99),
)


def pose_of(position: Any, orientation: Any, neutral_height_m: float) -> np.ndarray:
    """Suite pose (x, y, z heave, roll, pitch, yaw) of a ``Point``/``Vector3`` + quaternion."""
    rpy = wire.rpy_of_quaternion(orientation.x, orientation.y, orientation.z, orientation.w)
    return np.array([position.x, position.y, position.z - neutral_height_m, *rpy])


def _vec(v: Any) -> List[float]:
    return [v.x, v.y, v.z]


def trajectory_arrays(msg: MultiDOFJointTrajectory, neutral_height_m: float
                      ) -> Tuple[np.ndarray, np.ndarray, Optional[np.ndarray],
                                 Optional[np.ndarray]]:
    """Return times from start [s], poses, pose rates, pose accelerations of a trajectory.

    Rates and accelerations are None unless every point gives them (world twist and
    acceleration, converted to Euler-angle derivatives).
    """
    pts = list(msg.points)
    if len(msg.joint_names) != 1 or not pts or any(len(p.transforms) < 1 for p in pts):
        raise ValueError(f'one joint (the platform) and points with a transform each, got '
                         f'joints {list(msg.joint_names)} and {len(pts)} points')
    times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts])
    poses = np.array([pose_of(p.transforms[0].translation, p.transforms[0].rotation,
                              neutral_height_m) for p in pts])
    rates = accels = None
    if all(len(p.velocities) >= 1 for p in pts):
        twist = np.array([_vec(p.velocities[0].linear) + _vec(p.velocities[0].angular)
                          for p in pts])
        rates = np.hstack([twist[:, :3], angular_velocity_to_euler_rates(poses[:, 3:],
                                                                         twist[:, 3:])])
        if all(len(p.accelerations) >= 1 for p in pts):
            acc = np.array([_vec(p.accelerations[0].linear) + _vec(p.accelerations[0].angular)
                            for p in pts])
            accels = accel_to_pose_accels(poses, rates, acc)
    return times, poses, rates, accels


class CommandNode(Node):
    """Streams the commanded motion, lockstep or realtime (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        v = declare_parameters(self, PARAMETERS)
        params = load_params(v['params_file'] or default_params_path())
        self.platform = build_platform(params)
        rate = v['step_rate_hz'] or float(params.control.rate_hz)
        limits = PathLimits(tuple(v['velocity_limits']), tuple(v['acceleration_limits']),
                            tuple(v['jerk_limits']))
        realtime = v['timing_mode'] == 'realtime'
        self.io = CommandIO(self.platform, CommandIOConfig(
            dt_ns=int(round(1e9 / rate)), lookahead_steps=int(v['lookahead_steps']),
            end_step=0 if realtime else int(round(v['end_time_s'] * rate)), limits=limits,
            margin_m=v['workspace_margin_m'], check_rate_hz=v['check_rate_hz'],
            realtime=realtime), self._log)
        self._pubs = {
            topics.TOPIC_DEMAND: self.create_publisher(
                PlatformMotion, endpoint_name(topics.TOPIC_DEMAND), topics.QOS_STREAM),
            TOPIC_COMMAND_STATUS: self.create_publisher(
                TrajectoryStatus, endpoint_name(TOPIC_COMMAND_STATUS), topics.QOS_STATUS)}
        self.reporter = LockstepReporter(self, NODE_NAME, tuple(self._pubs), v['stall_warning_s'],
                                         realtime=realtime)
        self.conflicts = ConflictWatch(self, {topics.TOPIC_DEMAND: 1, topics.TOPIC_CLOCK: 1},
                                       grace_s=conflict_grace_s(v['timing_mode']))
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(REPORT_PERIOD_S, self._check_conflicts, clock=steady)
        self._gate = StartGate(self, parse_subscriber_counts(v['wait_for_subscribers']),
                               inputs={topics.TOPIC_CLOCK: 'plant'}, reporter=self.reporter)
        self._last_tick_ns = 0
        if realtime:
            make_process_realtime(v['realtime_priority'], self._log, NODE_NAME,
                                  v['publish_rate_hz'])
            self._follower = RealtimeFollower(
                self, self._gate, self._pubs, self.reporter, self.io.config.dt_ns,
                v['publish_rate_hz'], int(round(v['end_time_s'] * 1e9)),
                v['wait_for_plant_running'], self._answer_time, self._publish)
        else:
            self._ticks = ClockFollower(self, self._gate, self._pubs, self.reporter,
                                        self.io.config.dt_ns, self._answer_tick)
        self.create_subscription(PoseStamped, endpoint_name(TOPIC_GOAL_POSE), self._on_goal, 10)
        self.create_subscription(MultiDOFJointTrajectory,
                                 endpoint_name(TOPIC_TRAJECTORY_COMMAND), self._on_trajectory, 10)
        self._publish(self.io.command_outcome())

    def _log(self, level: str, text: str) -> None:
        log_to(self.get_logger(), level, text)

    def _publish(self, outputs: List[Tuple[str, bytes]]) -> None:
        publish_outputs(self.context, self._pubs, outputs, self.reporter)

    # ---------------------------------------------------------------- commands
    def _on_goal(self, msg: PoseStamped) -> None:
        if msg.header.frame_id not in ('', topics.WORLD_FRAME):
            self.io.refuse(f"pose_setpoint: frame '{msg.header.frame_id}': only "
                            f"'{topics.WORLD_FRAME}' (or empty)")
        else:
            goal = pose_of(msg.pose.position, msg.pose.orientation,
                           self.platform.neutral_height_m)
            if np.all(np.isfinite(goal)):
                self.io.set_point(goal)
            else:
                self.io.refuse('pose_setpoint: not finite')
        self._publish(self.io.command_outcome(self._last_tick_ns))

    def _on_trajectory(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            times, poses, rates, accels = trajectory_arrays(msg, self.platform.neutral_height_m)
            if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(times))):
                raise ValueError('a time or pose is not finite')
        except ValueError as err:
            self.io.refuse(f'trajectory: {err}')
        else:
            start = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            self.io.trajectory(times, poses, rates, accels, start_s=start)
        self._publish(self.io.command_outcome(self._last_tick_ns))

    # ---------------------------------------------------------------- lockstep
    def _answer_tick(self, stamp_ns: int) -> Optional[int]:
        self._last_tick_ns = stamp_ns
        self._publish(self.io.on_tick(stamp_ns))
        return self.io.last_step if self.io.finished else None

    def _answer_time(self, stamp_ns: int) -> List[Tuple[str, bytes]]:
        self._last_tick_ns = stamp_ns
        return self.io.on_realtime_time(stamp_ns)

    def _check_conflicts(self) -> None:
        if self.reporter.state == LockstepReport.STATE_FAILED:
            return
        text = self.conflicts.check()
        if text:
            self.reporter.counters['conflicts'] = 1
            self.reporter.fail(f'command: {text}')


def main(args: Optional[List[str]] = None) -> int:
    """Entry point of ``ros2 run stewart_sim command``."""
    return run_node(CommandNode, NODE_NAME, args, parameters=PARAMETERS)


if __name__ == '__main__':
    sys.exit(main())
