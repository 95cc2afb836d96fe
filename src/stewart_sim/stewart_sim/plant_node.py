"""Plant simulator node: the "real machine" of the suite, on DDS.

Thin adapter over :class:`stewart_sim.plant_core.PlantCore` (exact multibody forward dynamics,
sensors, safe action). Two timing modes:

``lockstep`` (default)
    Step k's outputs (``/clock`` t_k, LegState, JointState, true motion) are published, then the
    node waits for the ActuatorCurrents with ``step == k``; only then does it integrate
    [t_k, t_k + dt] and publish step k+1. Bit-identical from run to run; as fast as the graph
    allows. While waiting it re-publishes step k every ``republish_period_s`` (wall) so a message
    lost before discovery completed cannot stall the run.
``realtime``
    Steps on the wall clock at ``rate_hz`` with a zero-order hold of the latest command, like a
    real machine; reports achieved rate and period jitter.

Safety: a watchdog (wall clock) puts the plant in the safe state when no fresh valid command has
arrived within ``watchdog_timeout_s``; it leaves it on a fresh valid command or a reset. Commands
that are non-finite, of the wrong size or beyond ``max_command_current_a`` are rejected, counted
and reported, never integrated.
"""
from __future__ import annotations

import os
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from geometry_msgs.msg import Point
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray

from stewart_control.ros_params import descriptor
from stewart_control.spin import spin
from stewart_control import convert
from stewart_control.topics import (QOS_CLOCK, QOS_DISPLAY, QOS_STATUS, QOS_STREAM,
                                    SERVICE_RESET_PLANT, TOPIC_CLOCK, TOPIC_CURRENTS,
                                    TOPIC_JOINT_STATES, TOPIC_LEG_STATE, TOPIC_MARKERS,
                                    TOPIC_PLANT_STATUS, TOPIC_TRUE_MOTION, WORLD_FRAME)
from stewart_interfaces.msg import ActuatorCurrents, PlantStatus
from stewart_interfaces.srv import ResetPlant
from stewart_model import build_platform, default_params_path, load_params
from stewart_model.errors import StewartError
from stewart_sim.plant_core import SAFE_ACTIONS, PlantCore, SafetyConfig, SensorConfig

__all__ = ['PlantNode', 'PlantNodeConfig', 'main']

TIMING_MODES = ('lockstep', 'realtime')
_MODE_NAMES = {PlantStatus.MODE_RUNNING: 'running', PlantStatus.MODE_WAITING: 'waiting',
               PlantStatus.MODE_SAFE_STATE: 'safe_state', PlantStatus.MODE_END_STOP: 'end_stop'}


@dataclass(frozen=True)
class PlantNodeConfig:
    """The node's parameters, read once at start (see the descriptors for units)."""

    params_file: str
    timing_mode: str
    rate_hz: float
    substeps: int
    initial_pose: tuple[float, ...]
    encoder_counts_per_rev: int
    length_noise_m: float
    velocity_noise_m_s: float
    force_noise_n: float
    seed: int
    watchdog_timeout_s: float
    safe_action: str
    max_command_current_a: float
    marker_rate_hz: float
    monitor_rate_hz: float
    realtime_priority: int
    status_rate_hz: float
    republish_period_s: float
    wait_for_subscribers: int


def _descriptor(text: str, *, read_only: bool = True, lo: float | None = None,
                hi: float | None = None, integer: bool = False) -> ParameterDescriptor:
    if integer:
        return descriptor(text, read_only=read_only, imin=lo, imax=hi)  # type: ignore[arg-type]
    return descriptor(text, read_only=read_only, fmin=lo, fmax=hi)


class PlantNode(Node):
    """ROS 2 node around :class:`PlantCore`; see the module docstring."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('plant', **kwargs)
        self.cfg = self._declare_and_read()
        params = load_params(self.cfg.params_file or default_params_path())
        self.platform = build_platform(params)
        limit = self.cfg.max_command_current_a or params.actuator.current_limit_a
        self.core = PlantCore(
            self.platform, dt_s=1.0 / self.cfg.rate_hz, substeps=self.cfg.substeps,
            sensor=SensorConfig(self.cfg.encoder_counts_per_rev, self.cfg.length_noise_m,
                                self.cfg.velocity_noise_m_s, self.cfg.force_noise_n,
                                self.cfg.seed),
            safety=SafetyConfig(max_command_current_a=limit * (1.0 + 1e-9),
                                safe_action=self.cfg.safe_action,
                                hold_kp_a_per_m=params.control.kp_a_per_m,
                                hold_kd_a_s_per_m=params.control.kd_a_s_per_m),
            initial_pose=self.cfg.initial_pose)
        self._dt_ns = int(round(1e9 / self.cfg.rate_hz))
        self._z0 = self.platform.neutral_height_m
        self._lock = threading.RLock()
        self._mode = PlantStatus.MODE_WAITING
        self._safe = False
        self._safe_entry_step = 0
        self._rejected = 0
        self._trips = 0
        self._episode_logged: set[str] = set()
        self._message = ''
        self._last_cmd_wall: float | None = None
        self._latest_cmd: np.ndarray | None = None
        self._last_applied = np.zeros(6)
        self._periods: deque[float] = deque(maxlen=20000)
        self._steps_at_status = 0
        self._wall_at_status = time.monotonic()
        self._marker_every = max(1, int(round(self.cfg.rate_hz / self.cfg.marker_rate_hz)))
        self._monitor_every = (1 if self.cfg.monitor_rate_hz <= 0.0 else
                               max(1, int(round(self.cfg.rate_hz / self.cfg.monitor_rate_hz))))

        self.pub_clock = self.create_publisher(Clock, TOPIC_CLOCK, QOS_CLOCK)
        self.pub_legs = self.create_publisher(convert.LegState, TOPIC_LEG_STATE, QOS_STREAM)
        self.pub_joints = self.create_publisher(convert.JointState, TOPIC_JOINT_STATES, QOS_STREAM)
        self.pub_motion = self.create_publisher(convert.PlatformMotion, TOPIC_TRUE_MOTION,
                                                QOS_STREAM)
        self.pub_status = self.create_publisher(PlantStatus, TOPIC_PLANT_STATUS, QOS_STATUS)
        self.pub_markers = self.create_publisher(MarkerArray, TOPIC_MARKERS, QOS_DISPLAY)
        self.create_subscription(ActuatorCurrents, TOPIC_CURRENTS, self._on_currents, QOS_STREAM)
        self.create_service(ResetPlant, SERVICE_RESET_PLANT, self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0 / self.cfg.status_rate_hz, self._publish_status)
        self._running = True
        self.realtime_priority_granted = False     # set by the stepping thread if granted
        if self.cfg.timing_mode == 'lockstep':
            self.create_timer(self.cfg.republish_period_s, self._on_republish)
            self.create_timer(0.02, self._on_watchdog)
            self._safe_timer = self.create_timer(1.0 / self.cfg.rate_hz, self._on_safe_step)
            self._safe_timer.cancel()
            self._thread = None
        else:
            self._thread = threading.Thread(target=self._realtime_loop, daemon=True)
        self._publish_outputs()
        if self._thread is not None:
            self._thread.start()
        self.get_logger().info(
            f'plant ready: {self.cfg.timing_mode}, {self.cfg.rate_hz:g} Hz, '
            f'safe action {self.cfg.safe_action}, watchdog {self.cfg.watchdog_timeout_s:g} s, '
            f'params {self.cfg.params_file or default_params_path()}')

    # -- parameters ---------------------------------------------------------------------------
    def _declare_and_read(self) -> PlantNodeConfig:
        d = _descriptor
        self.declare_parameter('params_file', '', d(
            'platform parameter YAML (stewart_model format); empty = the installed default'))
        self.declare_parameter('timing_mode', 'lockstep', d(
            f'stepping: {" | ".join(TIMING_MODES)} (lockstep waits for each command)'))
        self.declare_parameter('rate_hz', 1000.0, d('plant step rate (Hz); dt = 1/rate_hz',
                                                    lo=10.0, hi=100000.0))
        self.declare_parameter('substeps', 1, d('RK4 substeps per step (1)', lo=1, hi=100,
                                                integer=True))
        self.declare_parameter('initial_pose', [0.0] * 6, d(
            'start pose at rest: x, y, heave z (m, world), roll, pitch, yaw (rad)'))
        self.declare_parameter('encoder_counts_per_rev', 131072, d(
            'motor encoder counts per screw revolution (1); 0 = ideal length sensor',
            lo=0, hi=1 << 30, integer=True))
        self.declare_parameter('length_noise_m', 0.0, d('leg length noise std (m)', lo=0.0,
                                                        hi=0.01))
        self.declare_parameter('velocity_noise_m_s', 0.0, d('leg velocity noise std (m/s)',
                                                            lo=0.0, hi=1.0))
        self.declare_parameter('force_noise_n', 0.0, d('axial force noise std (N)', lo=0.0,
                                                       hi=1e4))
        self.declare_parameter('seed', 0, d('sensor noise seed (1)', lo=0, hi=2**31 - 1,
                                            integer=True))
        self.declare_parameter('watchdog_timeout_s', 0.5, d(
            'safe state when no fresh valid command for this long (s, wall clock)',
            read_only=False, lo=0.001, hi=60.0))
        self.declare_parameter('safe_action', 'hold', d(
            f'safe state action: {" | ".join(SAFE_ACTIONS)} (hold = drive holds the lengths)',
            read_only=False))
        self.declare_parameter('max_command_current_a', 0.0, d(
            'reject commands beyond this |current| (A); 0 = the actuator current limit',
            lo=0.0, hi=1e4))
        self.declare_parameter('marker_rate_hz', 30.0, d('MarkerArray rate (Hz, sim time)',
                                                         lo=0.1, hi=1000.0))
        self.declare_parameter('monitor_rate_hz', 0.0, d(
            'rate of the monitoring topics /joint_states and /plant/true_motion (Hz, sim time); '
            '0 = every step. LegState and /clock are always published every step', lo=0.0,
            hi=1e5))
        self.declare_parameter('status_rate_hz', 10.0, d('PlantStatus rate (Hz, wall clock)',
                                                         lo=0.1, hi=100.0))
        self.declare_parameter('realtime_priority', 0, d(
            'realtime: SCHED_FIFO priority (1-99) of the stepping thread, as ros2_control '
            'does for its loop; 0 = normal scheduling. Needs CAP_SYS_NICE or an rtprio limit; '
            'if refused, the node logs it and runs normally', lo=0, hi=99, integer=True))
        self.declare_parameter('wait_for_subscribers', 0, d(
            'lockstep: integrate only once LegState and true motion have this many subscribers '
            '(e.g. 2 = controller + recorder) so nothing from t = 0 is lost (1)',
            lo=0, hi=100, integer=True))
        self.declare_parameter('republish_period_s', 0.2, d(
            'lockstep: re-publish the current step while waiting this long (s, wall)',
            lo=0.01, hi=10.0))
        g = self.get_parameter
        cfg = PlantNodeConfig(
            params_file=g('params_file').value, timing_mode=g('timing_mode').value,
            rate_hz=float(g('rate_hz').value), substeps=int(g('substeps').value),
            initial_pose=tuple(float(x) for x in g('initial_pose').value),
            encoder_counts_per_rev=int(g('encoder_counts_per_rev').value),
            length_noise_m=float(g('length_noise_m').value),
            velocity_noise_m_s=float(g('velocity_noise_m_s').value),
            force_noise_n=float(g('force_noise_n').value), seed=int(g('seed').value),
            watchdog_timeout_s=float(g('watchdog_timeout_s').value),
            safe_action=g('safe_action').value,
            max_command_current_a=float(g('max_command_current_a').value),
            marker_rate_hz=float(g('marker_rate_hz').value),
            monitor_rate_hz=float(g('monitor_rate_hz').value),
            realtime_priority=int(g('realtime_priority').value),
            status_rate_hz=float(g('status_rate_hz').value),
            republish_period_s=float(g('republish_period_s').value),
            wait_for_subscribers=int(g('wait_for_subscribers').value))
        if cfg.timing_mode not in TIMING_MODES:
            raise ValueError(f"parameter timing_mode: '{cfg.timing_mode}' is not one of "
                             f"{', '.join(TIMING_MODES)}")
        if cfg.safe_action not in SAFE_ACTIONS:
            raise ValueError(f"parameter safe_action: '{cfg.safe_action}' is not one of "
                             f"{', '.join(SAFE_ACTIONS)}")
        if len(cfg.initial_pose) != 6:
            raise ValueError(f'parameter initial_pose: needs 6 values (x, y, z, roll, pitch, '
                             f'yaw), got {len(cfg.initial_pose)}')
        return cfg

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        for p in params:
            if p.name == 'safe_action' and p.value not in SAFE_ACTIONS:
                return SetParametersResult(successful=False, reason=(
                    f"safe_action '{p.value}' is not one of {', '.join(SAFE_ACTIONS)}"))
        for p in params:
            if p.name == 'safe_action':
                self.core.safety = SafetyConfig(self.core.safety.max_command_current_a, p.value,
                                                self.core.safety.hold_kp_a_per_m,
                                                self.core.safety.hold_kd_a_s_per_m)
            elif p.name == 'watchdog_timeout_s':
                self.cfg = PlantNodeConfig(**{**self.cfg.__dict__,
                                              'watchdog_timeout_s': float(p.value)})
        return SetParametersResult(successful=True)

    # -- events -------------------------------------------------------------------------------
    def _event(self, key: str, text: str, error: bool = False) -> None:
        """Log once per episode (an episode ends when normal operation resumes)."""
        self._message = text
        if key not in self._episode_logged:
            self._episode_logged.add(key)
            (self.get_logger().error if error else self.get_logger().warn)(text)
            self._publish_status()

    def _enter_safe(self, why: str) -> None:
        if not self._safe:
            self._safe = True
            self._safe_entry_step = self.core.step_index
            self._trips += 1
            self._mode = PlantStatus.MODE_SAFE_STATE
            self._event('safe', f'entering safe state ({self.cfg.safe_action}): {why}', True)
            if self.cfg.timing_mode == 'lockstep':
                self._safe_timer.reset()

    def _leave_safe(self) -> None:
        if self._safe:
            self._safe = False
            self.core.clear_hold()
            if self.cfg.timing_mode == 'lockstep':
                self._safe_timer.cancel()
            self.get_logger().info('fresh valid command: leaving the safe state')
            self._message = 'left safe state'
        self._episode_logged.clear()

    # -- lockstep -----------------------------------------------------------------------------
    def _on_currents(self, msg: ActuatorCurrents) -> None:
        currents = np.asarray(msg.total_a, dtype=float)
        with self._lock:
            reason = self.core.check_command(currents)
            if reason is not None:
                self._rejected += 1
                self._event('reject', f'rejected command step {msg.step}: {reason}', True)
                return
            if self.cfg.timing_mode == 'realtime':
                self._latest_cmd, self._last_cmd_wall = currents, time.monotonic()
                return
            if self._safe and self._safe_entry_step <= msg.step <= self.core.step_index:
                # The plant kept stepping in the safe state while this command travelled: a
                # command computed after the trip is fresh; apply it now and resume lockstep.
                self._last_cmd_wall = time.monotonic()
                self._leave_safe()
                self._step(currents)
                return
            if msg.step < self.core.step_index:
                return  # a repeat of a command already applied (controller re-sent it)
            if not self._listeners_ready():
                return  # the controller re-sends on the next re-publication
            if msg.step > self.core.step_index:
                self._rejected += 1
                self._event('future', f'rejected command for step {msg.step}: the plant is at '
                            f'step {self.core.step_index}', True)
                return
            self._last_cmd_wall = time.monotonic()
            self._leave_safe()
            self._step(currents)

    def _listeners_ready(self) -> bool:
        n = self.cfg.wait_for_subscribers
        if n <= 0 or self.core.step_index > 0:
            return True
        if (self.pub_legs.get_subscription_count() >= n
                and self.pub_motion.get_subscription_count() >= n - 1):
            return True
        self._event('listeners', f'waiting for {n} subscribers on {TOPIC_LEG_STATE} before '
                    'the first step')
        return False

    def _on_republish(self) -> None:
        with self._lock:
            if not self._safe:
                self._publish_outputs()

    def _on_watchdog(self) -> None:
        with self._lock:
            if self._last_cmd_wall is None or self._safe:
                return
            if time.monotonic() - self._last_cmd_wall > self.cfg.watchdog_timeout_s:
                self._enter_safe(f'no fresh valid command for {self.cfg.watchdog_timeout_s:g} s '
                                 f'(waiting for step {self.core.step_index})')

    def _on_safe_step(self) -> None:
        with self._lock:
            if self._safe:
                self._step(self.core.safe_currents())

    # -- realtime -----------------------------------------------------------------------------
    def _realtime_loop(self) -> None:
        if self.cfg.realtime_priority > 0:
            self._raise_priority(self.cfg.realtime_priority)
        period = 1.0 / self.cfg.rate_hz
        next_wall = time.monotonic()
        last_wall = next_wall
        while self._running and rclpy.ok(context=self.context):
            next_wall += period
            delay = next_wall - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -10 * period:
                next_wall = time.monotonic()  # far behind: re-anchor instead of bursting
            now = time.monotonic()
            with self._lock:
                self._periods.append(now - last_wall)
                last_wall = now
                fresh = (self._last_cmd_wall is not None
                         and now - self._last_cmd_wall <= self.cfg.watchdog_timeout_s)
                if fresh:
                    self._leave_safe()
                    self._mode = PlantStatus.MODE_RUNNING
                    currents = self._latest_cmd
                else:
                    if self._last_cmd_wall is not None:
                        self._enter_safe(f'no fresh valid command for '
                                         f'{self.cfg.watchdog_timeout_s:g} s')
                    currents = self.core.safe_currents()  # waiting: the drive holds
                try:
                    self._step(currents)
                except (StewartError, ValueError) as err:
                    self._event('step', f'step failed: {err}', True)
                except Exception:  # noqa: BLE001 - publishing while the context shuts down
                    if self._running and rclpy.ok(context=self.context):
                        raise
                    return

    def _raise_priority(self, priority: int) -> None:
        """SCHED_FIFO for this (the stepping) thread; the GIL is then handed over promptly."""
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            self.realtime_priority_granted = True
        except (PermissionError, OSError, AttributeError) as err:
            self.get_logger().warning(f'realtime_priority {priority}: not granted ({err}); '
                                      'stepping with normal scheduling.')
            return
        # A FIFO thread waiting for the GIL would otherwise wait up to CPython's 5 ms switch
        # interval for the executor thread to let go of it.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.1 / self.cfg.rate_hz))
        self.get_logger().info(f'stepping thread at SCHED_FIFO priority {priority}.')

    # -- stepping and output ------------------------------------------------------------------
    def _step(self, currents: np.ndarray) -> None:
        self.core.step(currents)
        self._last_applied = np.asarray(currents, dtype=float)
        if not self._safe:
            self._mode = PlantStatus.MODE_RUNNING
        if np.any(self.core.outputs.end_stop_force_n != 0.0) and not self._safe:
            self._mode = PlantStatus.MODE_END_STOP
        self._publish_outputs()

    def _publish_outputs(self) -> None:
        stamp_ns = self.core.step_index * self._dt_ns
        stamp = convert.stamp_from_ns(stamp_ns)
        self.pub_clock.publish(Clock(clock=stamp))
        m = self.core.measurement
        self.pub_legs.publish(convert.legs_to_msg(stamp_ns, m.length_m, m.velocity_m_s,
                                                  m.force_n))
        if self.core.step_index % self._monitor_every == 0:
            self.pub_joints.publish(convert.legs_to_joint_state(stamp_ns, m.length_m,
                                                                m.velocity_m_s, m.force_n))
            out = self.core.outputs
            self.pub_motion.publish(convert.motion_to_msg(stamp_ns, out.pose, out.twist,
                                                          out.accel, self._z0))
        if self.core.step_index % self._marker_every == 0:
            self.pub_markers.publish(self._markers(stamp))

    def _markers(self, stamp: object) -> MarkerArray:
        base, top = self.core.leg_endpoints()
        out = self.core.outputs
        array = MarkerArray()

        def marker(mid: int, kind: int, ns: str) -> Marker:
            mk = Marker()
            mk.header.frame_id, mk.header.stamp = WORLD_FRAME, stamp
            mk.ns, mk.id, mk.type, mk.action = ns, mid, kind, Marker.ADD
            mk.pose.orientation.w = 1.0
            mk.color.a = 1.0
            return mk

        b = marker(0, Marker.CYLINDER, 'base')
        b.pose.position.z = -0.01
        b.scale.x = b.scale.y = 2.0 * float(np.max(np.linalg.norm(base[:, :2], axis=1)))
        b.scale.z = 0.02
        b.color.r = b.color.g = b.color.b = 0.5
        p = marker(1, Marker.CYLINDER, 'platform')
        p.pose = convert.pose_to_msg(out.pose, self._z0)
        p.scale.x = p.scale.y = 2.0 * self.platform.params.geometry.top_radius_m
        p.scale.z = 0.02
        p.color.r, p.color.g, p.color.b = 0.2, 0.4, 0.9
        legs = marker(2, Marker.LINE_LIST, 'legs')
        legs.scale.x = 0.03
        legs.color.r, legs.color.g, legs.color.b = 0.9, 0.5, 0.1
        joints = marker(3, Marker.SPHERE_LIST, 'joints')
        joints.scale.x = joints.scale.y = joints.scale.z = 0.05
        joints.color.r = joints.color.g = joints.color.b = 0.1
        for i in range(6):
            for pt in (base[i], top[i]):
                q = Point(x=float(pt[0]), y=float(pt[1]), z=float(pt[2]))
                legs.points.append(q)
                joints.points.append(q)
        array.markers = [b, p, legs, joints]
        return array

    def _publish_status(self) -> None:
        with self._lock:
            now = time.monotonic()
            steps = self.core.step_index
            elapsed = max(now - self._wall_at_status, 1e-9)
            status = PlantStatus()
            status.header.stamp = convert.stamp_from_ns(steps * self._dt_ns)
            status.mode = self._mode
            status.mode_name = _MODE_NAMES[self._mode]
            status.timing_mode = self.cfg.timing_mode
            status.step = steps
            status.sim_time_s = self.core.time_s
            status.achieved_rate_hz = (steps - self._steps_at_status) / elapsed
            if self._periods:
                dev = np.abs(np.asarray(self._periods) - 1.0 / self.cfg.rate_hz)
                status.jitter_p99_s = float(np.percentile(dev, 99))
                self._periods.clear()
            status.rejected_commands = self._rejected
            status.watchdog_trips = self._trips
            status.on_end_stop = [bool(f != 0.0) for f in self.core.outputs.end_stop_force_n]
            status.message = self._message
            self._steps_at_status, self._wall_at_status = steps, now
        self.pub_status.publish(status)

    def _on_reset(self, request: ResetPlant.Request,
                  response: ResetPlant.Response) -> ResetPlant.Response:
        pose = np.zeros(6) if request.neutral else np.asarray(request.pose, dtype=float)
        with self._lock:
            try:
                self.core.reset(pose)
            except (StewartError, ValueError) as err:
                response.success, response.message = False, f'reset refused: {err}'
                return response
            self._leave_safe()
            self._last_cmd_wall = None
            self._mode = PlantStatus.MODE_WAITING
            self._publish_outputs()
        response.success = True
        response.message = f'reset to pose {np.round(pose, 6).tolist()} at rest, t = 0'
        self.get_logger().info(response.message)
        return response

    def destroy_node(self) -> None:
        """Stop the realtime thread before the node goes away."""
        self._running = False
        if getattr(self, '_thread', None) is not None and self._thread.is_alive():
            self._thread.join(timeout=1.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the plant node (``ros2 run stewart_sim plant``)."""
    rclpy.init(args=args)
    try:
        node = PlantNode()
    except (ValueError, StewartError, OSError) as err:
        print(f'plant: invalid configuration: {err}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
