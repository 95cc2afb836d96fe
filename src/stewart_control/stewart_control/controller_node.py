"""Controller node: the paper's section 4 on DDS, a thin adapter over :mod:`.controller`.

Subscribes to the demand (PlatformMotion) and the measured legs (LegState); publishes the leg
currents (ActuatorCurrents), the forward-kinematics pose estimate (PoseEstimate), the demanded
legs as a JointState and a ControllerStatus (at ``status_rate_hz`` and on every event). The
service ``set_feedforward_model`` switches the inverse-dynamics model at run time.

Timing (``timing_mode``, read-only):

``lockstep`` (default)
    Exactly one command per plant step. When the node holds a LegState stamped ``t_k`` *and* a
    demand stamped ``t_k`` it computes the command once and publishes it stamped ``t_k`` with
    ``step = k = round(t_k / dt)``, ``dt = 1 / control_rate_hz`` (the plant stamps step ``k``
    with ``k * dt``, so the stamp is the truth and a restarted controller still agrees with
    the plant; ``control_rate_hz`` must equal the plant's ``rate_hz``, a mismatch is reported).
    A repeated LegState stamp (the plant re-publishing while it waits) re-publishes the same
    command without a second PID update. If no demand with that stamp arrives within
    ``demand_wait_timeout_s`` (wall clock), the latest demand is used (the last valid one at
    rest), reported once per episode. Before any demand has ever arrived the node waits
    without timeout (``wait_for_first_demand``, default true: deterministic start whatever the
    launch order); with it false it commands the neutral pose after the timeout.
``realtime``
    A command on every LegState with the latest demand (zero-order hold); ``step`` counts the
    commands. While LegState is missing for more than ``legstate_timeout_s`` (wall clock) the
    node keeps commanding at ``control_rate_hz`` without feedback (``stale_action``).

The PID step is the difference of successive LegState stamps (simulated time in lockstep).
"""
from __future__ import annotations

import dataclasses
import math
import sys
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, List, Optional, Tuple

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from stewart_control import convert
from stewart_control.spin import spin
from stewart_control.controller import (COMPENSATION_DOFS, FEEDFORWARD_MODELS, STALE_ACTIONS,
                                        Controller, ControllerConfig, Demand, LegMeasurement,
                                        StepOutput)
from stewart_control.topics import (QOS_STATUS, QOS_STREAM, SERVICE_SET_FEEDFORWARD_MODEL,
                                    TOPIC_CONTROLLER_STATUS, TOPIC_CURRENTS, TOPIC_DEMAND,
                                    TOPIC_DEMAND_JOINT_STATES, TOPIC_LEG_STATE,
                                    TOPIC_POSE_ESTIMATE, WORLD_FRAME)
from stewart_interfaces.msg import (ActuatorCurrents, ControllerStatus, LegState,
                                    PlatformMotion, PoseEstimate)
from stewart_interfaces.srv import SetFeedforwardModel
from stewart_model import build_platform, default_params_path, load_params
from stewart_model.errors import ParameterError

__all__ = ['ControllerNode', 'NodeSettings', 'TIMING_MODES', 'CONFIG_PARAMETERS', 'main']

TIMING_MODES: Tuple[str, ...] = ('lockstep', 'realtime')

#: ROS parameters that map one-to-one onto :class:`ControllerConfig` fields (run-time settable).
CONFIG_PARAMETERS: Tuple[str, ...] = (
    'feedforward_model', 'kp_a_per_m', 'ki_a_per_m_s', 'kd_a_s_per_m', 'integral_limit_a',
    'coupling_compensation', 'compensation_dofs', 'demanded_threshold_m',
    'demanded_threshold_rad', 'k_task_p', 'k_task_i_per_s', 'task_correction_limit_m',
    'task_correction_limit_rad', 'legstate_timeout_s', 'stale_action', 'demand_stroke_margin_m',
    'demand_condition_limit')

_DEMAND_BUFFER = 64        # demands kept by stamp (lockstep look-up), ~64 ms at 1 kHz
_SUPERVISOR_PERIOD_S = 0.01
_LOCKSTEP_GAP_S = 1.0      # lockstep: a LegState gap reported only beyond this (wall)


@dataclass(frozen=True)
class NodeSettings:
    """Node-level settings (read once; the controller's own live in ControllerConfig).

    Attributes
    ----------
    params_file : str
        Platform YAML; empty for the installed default.
    timing_mode : str
        ``lockstep`` or ``realtime``.
    control_rate_hz : float
        Control (= plant) rate [Hz]: lockstep step numbering, first PID step, realtime stale
        command rate.
    demand_wait_timeout_s : float
        Lockstep: wall time to wait for the demand of a step before using the latest [s].
    status_rate_hz : float
        ControllerStatus rate [Hz].
    monitor_rate_hz : float
        Rate of PoseEstimate and the demanded-legs JointState [Hz, sim time]; 0 = every step.
    wait_for_first_demand : bool
        Lockstep: wait without timeout until a first demand has ever arrived.
    """

    params_file: str
    timing_mode: str
    control_rate_hz: float
    demand_wait_timeout_s: float
    status_rate_hz: float
    monitor_rate_hz: float
    wait_for_first_demand: bool = True


def _fp(text: str, lo: float, hi: float, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, read_only=read_only, floating_point_range=[
        FloatingPointRange(from_value=float(lo), to_value=float(hi))])


def _txt(text: str, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, read_only=read_only)


class ControllerNode(Node):
    """ROS 2 node around :class:`stewart_control.controller.Controller` (module docstring).

    Raises
    ------
    ParameterError
        At construction, for an invalid parameter (named with its value) or platform file.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller', **kwargs)
        self.declare_parameter('params_file', '', _txt(
            'platform parameter YAML (stewart_model format); empty = installed default',
            read_only=True))
        path = self.get_parameter('params_file').value or str(default_params_path())
        params = load_params(path)
        self.platform = build_platform(params)
        self._z0 = self.platform.neutral_height_m
        self.settings = self._declare_node_settings(params, path)
        config = self._declare_config(params)
        self.core = Controller(self.platform, config)
        self._dt_ns = int(round(1e9 / self.settings.control_rate_hz))
        self._monitor_every = (1 if self.settings.monitor_rate_hz <= 0.0 else max(
            1, int(round(self.settings.control_rate_hz / self.settings.monitor_rate_hz))))

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._demands: 'OrderedDict[int, Demand]' = OrderedDict()
        self._latest_demand: Optional[Demand] = None
        self._latest_demand_ns: Optional[int] = None
        self._pending: Optional[Tuple[int, LegMeasurement, float]] = None
        self._last_legs: Optional[LegMeasurement] = None
        self._last_legs_ns: Optional[int] = None
        self._last_legs_wall = -math.inf
        # (stamp_ns, step, output of that step, feedforward model it used)
        self._last: Optional[Tuple[int, int, StepOutput, str]] = None
        self._step_counter = 0
        self._episodes: set = set()
        self._message = ''
        self._wall_stale = False
        self._last_stale_pub = -math.inf
        self._last_sat_any = False

        self._first_sent = False
        self.pub_currents = self.create_publisher(ActuatorCurrents, TOPIC_CURRENTS, QOS_STREAM)
        self.pub_estimate = self.create_publisher(PoseEstimate, TOPIC_POSE_ESTIMATE, QOS_STREAM)
        self.pub_joints = self.create_publisher(JointState, TOPIC_DEMAND_JOINT_STATES,
                                                QOS_STREAM)
        self.pub_status = self.create_publisher(ControllerStatus, TOPIC_CONTROLLER_STATUS,
                                                QOS_STATUS)
        self.create_subscription(PlatformMotion, TOPIC_DEMAND, self._on_demand, QOS_STREAM)
        self.create_subscription(LegState, TOPIC_LEG_STATE, self._on_legs, QOS_STREAM)
        self.create_service(SetFeedforwardModel, SERVICE_SET_FEEDFORWARD_MODEL,
                            self._on_set_model)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(1.0 / self.settings.status_rate_hz, self._publish_status,
                          clock=self._steady)
        period = _SUPERVISOR_PERIOD_S
        if self.settings.timing_mode == 'realtime':
            period = min(period, 1.0 / self.settings.control_rate_hz)
        self.create_timer(period, self._supervise, clock=self._steady)
        c = self.core.config
        self.get_logger().info(
            f'controller ready: {self.settings.timing_mode}, {self.settings.control_rate_hz:g} '
            f'Hz, feedforward {c.feedforward_model}, gains kp={c.kp_a_per_m:g} A/m '
            f'ki={c.ki_a_per_m_s:g} A/(m s) kd={c.kd_a_s_per_m:g} A s/m, coupling compensation '
            f'{"on" if c.coupling_compensation else "off"}, params {path}')
        self._publish_status()

    # ------------------------------------------------------------------ parameters
    def _declare_node_settings(self, params: Any, path: str) -> NodeSettings:
        self.declare_parameter('timing_mode', 'lockstep', _txt(
            f'{" | ".join(TIMING_MODES)}: lockstep = one command per plant step (waits for the '
            'demand of that step); realtime = on every LegState with the latest demand',
            read_only=True))
        self.declare_parameter('control_rate_hz', float(params.control.rate_hz), _fp(
            'control rate (Hz), must equal the plant rate_hz; lockstep step = round(t / dt), '
            'dt = 1/rate; default from the platform file control.rate_hz', 1.0, 1.0e5,
            read_only=True))
        self.declare_parameter('demand_wait_timeout_s', 0.2, _fp(
            'lockstep: wall time (s) to wait for the demand stamped like the LegState before '
            'using the latest demand; keep below the plant watchdog', 1.0e-3, 60.0))
        self.declare_parameter('status_rate_hz', 10.0, _fp(
            'ControllerStatus publication rate (Hz), plus one on every event', 0.1, 1000.0,
            read_only=True))
        self.declare_parameter('monitor_rate_hz', 0.0, _fp(
            'rate of the monitoring topics PoseEstimate and the demanded-legs JointState (Hz, '
            'sim time); 0 = every step. ActuatorCurrents is always published every step', 0.0,
            1.0e5, read_only=True))
        self.declare_parameter('wait_for_subscribers', 0, ParameterDescriptor(
            description='lockstep: publish the first command only once the currents topic has '
            'this many subscribers (e.g. 2 = plant + recorder), so a bag holds it (1)',
            read_only=True, integer_range=[IntegerRange(from_value=0, to_value=100, step=1)]))
        self.declare_parameter('wait_for_first_demand', True, _txt(
            'lockstep: until a first demand has ever arrived, wait for it without timeout (the '
            'plant arms its watchdog only after its first command), so the start is '
            'deterministic whatever the launch order; false: neutral after the timeout'))
        s = NodeSettings(
            params_file=path,
            timing_mode=self.get_parameter('timing_mode').value,
            control_rate_hz=float(self.get_parameter('control_rate_hz').value),
            demand_wait_timeout_s=float(self.get_parameter('demand_wait_timeout_s').value),
            status_rate_hz=float(self.get_parameter('status_rate_hz').value),
            monitor_rate_hz=float(self.get_parameter('monitor_rate_hz').value),
            wait_for_first_demand=bool(self.get_parameter('wait_for_first_demand').value))
        if s.timing_mode not in TIMING_MODES:
            raise ParameterError(f'timing_mode: {s.timing_mode!r} is not valid; valid values '
                                 f'are {", ".join(repr(m) for m in TIMING_MODES)}.')
        return s

    def _declare_config(self, params: Any) -> ControllerConfig:
        defaults = ControllerConfig.from_params(params)
        big = 1.0e6
        descriptors = {
            'feedforward_model': _txt(
                f'inverse-dynamics model of the feedforward current: '
                f'{" | ".join(FEEDFORWARD_MODELS)} (none = zero feedforward)'),
            'kp_a_per_m': _fp('k_p, proportional gain on the leg length error (A/m); default '
                              'from the platform file control group', 0.0, big),
            'ki_a_per_m_s': _fp('k_i, integral gain on the leg length error (A/(m s)); default '
                                'from the platform file', 0.0, big),
            'kd_a_s_per_m': _fp('k_D, gain on the leg velocity error (A s/m); default from the '
                                'platform file', 0.0, big),
            'integral_limit_a': _fp('bound on the PID integral current |I| (A)', 1.0e-6, big),
            'coupling_compensation': _txt(
                'task-space coupling compensation (FK pose error in the undemanded DOFs -> '
                'leg length correction)'),
            'compensation_dofs': _txt(
                f'{" | ".join(COMPENSATION_DOFS)}: DOFs the compensation acts on'),
            'demanded_threshold_m': _fp(
                'a translation counts as demanded once the demand moves it this far (m) or '
                'this fast (m/s)', 1.0e-9, 1.0),
            'demanded_threshold_rad': _fp(
                'a rotation counts as demanded once the demand moves it this far (rad) or '
                'this fast (rad/s)', 1.0e-9, 1.0),
            'k_task_p': _fp('task-space proportional gain of the compensation (1, pose '
                            'correction per pose error; also on the twist error)', 0.0, 1.0e3),
            'k_task_i_per_s': _fp('task-space integral gain of the compensation (1/s)',
                                  0.0, 1.0e4),
            'task_correction_limit_m': _fp('bound on each translational pose correction (m)',
                                           1.0e-9, 1.0),
            'task_correction_limit_rad': _fp('bound on each rotational pose correction (rad)',
                                             1.0e-9, 1.0),
            'legstate_timeout_s': _fp('LegState older than this (s) stops the feedback',
                                      1.0e-6, 60.0),
            'stale_action': _txt(f'{" | ".join(STALE_ACTIONS)}: command while LegState is '
                                 'stale (feedforward only, or zero current)'),
            'demand_stroke_margin_m': _fp('reject demands whose legs come closer than this to '
                                          'a stroke end (m)', 0.0, 1.0),
            'demand_condition_limit': _fp('reject demands whose leg-Jacobian condition number '
                                          'exceeds this (1)', 1.0 + 1e-9, 1.0e12),
        }
        for name in CONFIG_PARAMETERS:
            value = getattr(defaults, name)
            self.declare_parameter(name, value, descriptors[name])
        values = {name: self.get_parameter(name).value for name in CONFIG_PARAMETERS}
        return defaults.replace(**values)   # ParameterError names a bad value

    def _validate_parameters(self, parameters: List[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in CONFIG_PARAMETERS}
        try:
            if changes:
                self.core.config.replace(**changes)
        except (ParameterError, ParameterException) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: List[Parameter]) -> None:
        changes = {p.name: p.value for p in parameters if p.name in CONFIG_PARAMETERS}
        if changes:
            self.core.reconfigure(**changes)
            self._event(f'parameters changed: {changes}', warn=False)
        for p in parameters:
            if p.name in ('demand_wait_timeout_s', 'wait_for_first_demand'):
                self.settings = dataclasses.replace(self.settings, **{p.name: p.value})

    def _on_set_model(self, request: SetFeedforwardModel.Request,
                      response: SetFeedforwardModel.Response) -> SetFeedforwardModel.Response:
        result = self.set_parameters([Parameter('feedforward_model', value=request.model)])[0]
        response.success = bool(result.successful)
        response.message = (f'feedforward model is now {request.model!r}' if result.successful
                            else result.reason)
        return response

    # ------------------------------------------------------------------ events and status
    def _event(self, text: str, warn: bool = True) -> None:
        self._message = text
        if warn:   # rclpy's logger wants one severity per call site
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        self._publish_status()

    def _episode(self, key: str, active: bool, start: str, end: str) -> None:
        if active and key not in self._episodes:
            self._episodes.add(key)
            self._event(start)
        elif not active and key in self._episodes:
            self._episodes.discard(key)
            self._event(end, warn=False)

    def _publish_status(self) -> None:
        msg = ControllerStatus()
        c = self.core.config
        cmd = self._last[2] if self._last is not None else None
        msg.header.frame_id = WORLD_FRAME
        if cmd is not None:
            msg.header.stamp = convert.stamp_from_ns(self._last[0])
        msg.feedforward_model = c.feedforward_model
        msg.coupling_compensation = bool(c.coupling_compensation)
        msg.demand_valid = bool(cmd.demand_valid) if cmd is not None else True
        msg.legs_fresh = bool(cmd is not None and cmd.legs_fresh and not self._wall_stale)
        msg.saturated = ([bool(x) for x in cmd.saturated] if cmd is not None else [False] * 6)
        msg.saturation_events = int(self.core.saturation_events)
        msg.rejected_demands = int(self.core.rejected_demands)
        msg.message = self._message
        self.pub_status.publish(msg)

    # ------------------------------------------------------------------ callbacks
    def _on_demand(self, msg: PlatformMotion) -> None:
        stamp_ns = convert.ns_from_stamp(msg.header.stamp)
        pose, twist, accel = convert.motion_from_msg(msg, self._z0)
        demand = Demand(pose, twist, accel)
        self._demands[stamp_ns] = demand
        self._demands.move_to_end(stamp_ns)
        while len(self._demands) > _DEMAND_BUFFER:
            self._demands.popitem(last=False)
        self._latest_demand, self._latest_demand_ns = demand, stamp_ns
        self._episode('first_demand', False, '', 'first demand arrived')
        if self._pending is not None and self._pending[0] == stamp_ns:
            self._try_compute()

    def _on_legs(self, msg: LegState) -> None:
        stamp_ns = convert.ns_from_stamp(msg.header.stamp)
        length, velocity, force = convert.legs_from_msg(msg)
        legs = LegMeasurement(length, velocity, force)
        self._last_legs_wall = self._now_wall()
        if self._wall_stale:
            self._wall_stale = False
            self._episode('wall_stale', False, '', 'LegState arriving again')
        if self.settings.timing_mode == 'realtime':
            self._last_legs, self._last_legs_ns = legs, stamp_ns
            self._compute(stamp_ns, self._step_counter, self._latest_demand, legs)
            return
        if self._last is not None and stamp_ns == self._last[0]:
            self._publish(*self._last)     # plant re-publishing while it waits: idempotent
            return
        if self._pending is not None and self._pending[0] == stamp_ns:
            return                          # still waiting for this step's demand
        self._last_legs, self._last_legs_ns = legs, stamp_ns
        self._pending = (stamp_ns, legs, self._now_wall())
        self._try_compute()

    def _try_compute(self, use_latest: bool = False) -> None:
        assert self._pending is not None
        stamp_ns, legs, _ = self._pending
        demand = self._demands.get(stamp_ns)
        if demand is None and not use_latest:
            return
        self._episode('demand_wait', demand is None,
                      f'no demand stamped {stamp_ns * 1e-9:.6f} s within '
                      f'{self.settings.demand_wait_timeout_s:g} s: using the latest demand '
                      + (f'(stamped {self._latest_demand_ns * 1e-9:.6f} s)'
                         if self._latest_demand is not None else '(none yet: neutral pose)'),
                      'demands arriving in step again')
        if demand is None:
            demand = self._latest_demand
        self._pending = None
        step = int(round(stamp_ns / self._dt_ns))
        self._episode('step_grid', abs(stamp_ns - step * self._dt_ns) > self._dt_ns // 100,
                      f'LegState stamp {stamp_ns} ns is not a multiple of 1/control_rate_hz '
                      f'({self._dt_ns} ns): set control_rate_hz to the plant rate_hz',
                      'LegState stamps on the control grid again')
        self._compute(stamp_ns, step, demand, legs)

    def _compute(self, stamp_ns: int, step: int, demand: Optional[Demand],
                 legs: Optional[LegMeasurement]) -> None:
        if self._last is not None and stamp_ns < self._last[0]:
            self._event(f'LegState time went back ({self._last[0]} -> {stamp_ns} ns): plant '
                        'reset, controller reset')
            self.core.reset()
            self._step_counter = 0
            if self.settings.timing_mode == 'realtime':
                step = 0
        # The allocation-free step: its output arrays stay valid until the next step, which
        # is all the re-publishing of a repeated stamp needs. The exact condition number of
        # the estimate only on the steps that publish it.
        cmd = self.core.step_arrays(
            stamp_ns * 1e-9, *((demand.pose, demand.twist, demand.accel)
                               if demand is not None else (None, None, None)),
            *((legs.length_m, legs.velocity_m_s, legs.force_n)
              if legs is not None else (None, None, None)),
            monitor=step % self._monitor_every == 0)
        for text in cmd.events:
            self._event(text)
        self._last = (stamp_ns, step, cmd, self.core.config.feedforward_model)
        self._step_counter = step + 1
        self._publish(*self._last)

    def _supervise(self) -> None:
        now = self._now_wall()
        if self._pending is not None and \
                now - self._pending[2] > self.settings.demand_wait_timeout_s:
            if self._latest_demand is None and self.settings.wait_for_first_demand:
                self._episode('first_demand', True, 'waiting for a first demand on '
                              f'{TOPIC_DEMAND} (wait_for_first_demand)', 'first demand arrived')
            else:
                self._try_compute(use_latest=True)
        # Only after a first LegState: before it, legs_fresh is simply false in the status.
        timeout_s = self.core.config.legstate_timeout_s
        if self.settings.timing_mode == 'lockstep':
            # The plant waits for our command and re-publishes only every ~0.2 s: a gap while
            # a step is pending here is ours, and shorter gaps are its normal re-publish rhythm.
            timeout_s = max(timeout_s, _LOCKSTEP_GAP_S)
        stale = math.isfinite(self._last_legs_wall) and self._pending is None and \
            now - self._last_legs_wall > timeout_s
        if stale and not self._wall_stale:
            self._wall_stale = True
            # Lockstep commands only on a LegState: nothing to publish, report it. Realtime
            # keeps commanding below and the core reports the stopped feedback.
            self._episode('wall_stale', True,
                          f'no LegState for more than {timeout_s:g} s (wall)',
                          'LegState arriving again')
        if self.settings.timing_mode == 'realtime' and stale \
                and now - self._last_stale_pub >= 1.0 / self.settings.control_rate_hz:
            # Keep commanding (feedforward or zero) on the demand; the core sees the age grow.
            self._last_stale_pub = now
            base_ns = self._last_legs_ns if self._last_legs_ns is not None else 0
            age_ns = int(min(now - self._last_legs_wall, 1e6) * 1e9)
            stamp_ns = max(base_ns + age_ns,
                           (self._last[0] + 1) if self._last is not None else 0)
            self._compute(stamp_ns, self._step_counter, self._latest_demand, None)

    def _now_wall(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ publishing
    def _publish(self, stamp_ns: int, step: int, cmd: StepOutput, model: str) -> None:
        need = int(self.get_parameter('wait_for_subscribers').value)
        if not self._first_sent and need > 0 and \
                self.pub_currents.get_subscription_count() < need:
            return  # the plant re-publishes this step; the repeat re-sends this command
        self._first_sent = True
        stamp = convert.stamp_from_ns(stamp_ns)
        out = ActuatorCurrents()
        out.header.stamp = stamp
        out.header.frame_id = WORLD_FRAME
        out.step = int(step)
        out.total_a = [float(x) for x in cmd.total_a]
        out.feedforward_a = [float(x) for x in cmd.feedforward_a]
        out.feedback_a = [float(x) for x in cmd.feedback_a]
        out.saturated = [bool(x) for x in cmd.saturated]
        out.demanded_length_m = [float(x) for x in cmd.demanded_length_m]
        out.demanded_velocity_m_s = [float(x) for x in cmd.demanded_velocity_m_s]
        out.demanded_force_n = [float(x) for x in cmd.demanded_force_n]
        out.feedforward_model = model
        self.pub_currents.publish(out)
        if step % self._monitor_every == 0:
            self._publish_monitoring(stamp, stamp_ns, cmd)
        if cmd.saturated.any() != bool(self._last_sat_any):
            self._last_sat_any = bool(cmd.saturated.any())
            self._publish_status()

    def _publish_monitoring(self, stamp: Any, stamp_ns: int, cmd: StepOutput) -> None:
        """PoseEstimate and the demanded legs as a JointState (at ``monitor_rate_hz``)."""
        est = PoseEstimate()
        est.header.stamp = stamp
        est.header.frame_id = WORLD_FRAME
        est.pose = convert.pose_to_msg(cmd.estimate_pose, self._z0)
        est.converged = cmd.estimate_converged
        est.iterations = cmd.estimate_iterations
        est.residual_m = cmd.estimate_residual_m
        est.jacobian_condition = cmd.estimate_jacobian_condition
        self.pub_estimate.publish(est)

        self.pub_joints.publish(convert.legs_to_joint_state(
            stamp_ns, cmd.demanded_length_m, cmd.demanded_velocity_m_s, cmd.demanded_force_n))


def main(args: Optional[List[str]] = None) -> None:
    """Run the controller node (``ros2 run stewart_control controller``)."""
    rclpy.init(args=args)
    node: Optional[ControllerNode] = None
    code = 0
    try:
        node = ControllerNode()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, ParameterException) as err:
        print(f'controller: invalid parameter: {err}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        sys.exit(code)


if __name__ == '__main__':
    main()
