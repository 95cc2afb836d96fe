"""Trajectory node: streams a checked demand profile on /platform/demand.

Thin adapter around :mod:`stewart_sim.profiles`: parameters are read once into a frozen
:class:`TrajectoryConfig`, the profile is built and checked (limits, leg strokes) before the first
demand, and the node then publishes ``PlatformMotion`` demands:

* ``timing_mode: lockstep`` (default): exactly one demand per ``/clock`` tick, stamped with that
  tick's time. A repeated tick (the plant re-publishes while it waits) re-sends the same demand;
  a tick earlier than the last one starts a new episode (profile time restarts).
* ``timing_mode: realtime``: a timer at ``publish_rate_hz`` on the node clock (sim time when
  ``use_sim_time`` is true), stamped with the clock's time.

Profile time ``t = 0`` is the first tick seen. After the profile (including ``final_hold_s``) the
state is DONE and the final demand keeps being published so lockstep continues. A profile that
fails its checks is REFUSED: the status names the first violating time and leg (or DOF), an error
is logged, and no demand is ever published; the node stays alive. Invalid parameters (e.g. an
unknown profile name) stop the node at start with exit code 2.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from stewart_control.spin import spin
from stewart_control import topics
from stewart_control.convert import motion_to_msg, ns_from_stamp, stamp_from_ns
from stewart_interfaces.msg import PlatformMotion, TrajectoryStatus
from stewart_model import StewartError, build_platform, default_params_path, load_params
from stewart_sim.profiles import (DEFAULT_ACCELERATION_LIMITS, DEFAULT_VELOCITY_LIMITS,
                                  DOF_NAMES, HEAVE_SHAPES, LIMIT_POLICIES, PROFILE_NAMES, Limits,
                                  Profile, ProfileError, ProfileRefusedError, dof_index,
                                  prepare_profile)

__all__ = ['TIMING_MODES', 'TrajectoryConfig', 'TrajectoryNode', 'profile_arguments', 'main']

TIMING_MODES: Tuple[str, ...] = ('lockstep', 'realtime')
NODE_NAME = 'trajectory'
EXIT_BAD_PARAMETERS = 2


@dataclass(frozen=True)
class TrajectoryConfig:
    """The node's parameters, read once (see the descriptors in :data:`_PARAMETERS`)."""

    profile: str
    amplitude_m: float
    amplitude_rad: float
    frequency_hz: float
    cycles: float
    ramp_cycles: float
    smooth_start: bool
    dof: str
    phase_rad: float
    offset_m: float
    offset_rad: float
    rise_s: float
    hold_s: float
    heave_shape: str
    components_dof: Tuple[str, ...]
    components_amplitude: Tuple[float, ...]
    components_frequency_hz: Tuple[float, ...]
    components_phase_rad: Tuple[float, ...]
    components_offset: Tuple[float, ...]
    waypoint_file: str
    velocity_limits: Tuple[float, ...]
    acceleration_limits: Tuple[float, ...]
    limit_policy: str
    workspace_margin_m: float
    check_rate_hz: float
    start_delay_s: float
    final_hold_s: float
    params_file: str
    publish_rate_hz: float
    timing_mode: str
    status_period_s: float
    wait_for_subscribers: int

    def validate(self) -> None:
        """Check choices and array shapes; raise :class:`ProfileError` naming the parameter."""
        for name, valid in (('profile', PROFILE_NAMES), ('timing_mode', TIMING_MODES),
                            ('limit_policy', LIMIT_POLICIES), ('heave_shape', HEAVE_SHAPES)):
            value = getattr(self, name)
            if value not in valid:
                raise ProfileError(f'parameter {name}: {value!r} is not one of '
                                   f'{", ".join(valid)}.')
        for name in ('velocity_limits', 'acceleration_limits'):
            if len(getattr(self, name)) != 6:
                raise ProfileError(f'parameter {name}: expected 6 values (x, y, z, roll, pitch, '
                                   f'yaw), got {list(getattr(self, name))}.')
        if self.profile == 'sine':
            dof_index(self.dof)
            n = len(self.components_dof)
            for name in ('components_amplitude', 'components_frequency_hz'):
                if len(getattr(self, name)) != n:
                    raise ProfileError(f'parameter {name}: expected {n} values like '
                                       f'components_dof, got {list(getattr(self, name))}.')
            for name in ('components_phase_rad', 'components_offset'):
                if len(getattr(self, name)) not in (0, n):
                    raise ProfileError(f'parameter {name}: expected 0 or {n} values, got '
                                       f'{list(getattr(self, name))}.')
        if self.profile == 'waypoints' and not self.waypoint_file:
            raise ProfileError("parameter waypoint_file: profile 'waypoints' needs a file.")


def profile_arguments(cfg: TrajectoryConfig) -> Tuple[str, Dict[str, Any]]:
    """Map the node's flat parameters to :func:`stewart_sim.profiles.prepare_profile` arguments.

    Returns
    -------
    name, kwargs
        ``prepare_profile(name, platform, **kwargs)``.
    """
    args: Dict[str, Any] = dict(
        limits=Limits(tuple(cfg.velocity_limits), tuple(cfg.acceleration_limits)),
        limit_policy=cfg.limit_policy, check_rate_hz=cfg.check_rate_hz,
        workspace_margin_m=cfg.workspace_margin_m, start_delay_s=cfg.start_delay_s,
        final_hold_s=cfg.final_hold_s)
    sines = dict(cycles=cfg.cycles, ramp_cycles=cfg.ramp_cycles, smooth_start=cfg.smooth_start)
    if cfg.profile == 'heave_300mm':
        args.update(amplitude_m=cfg.amplitude_m, rise_s=cfg.rise_s, hold_s=cfg.hold_s,
                    shape=cfg.heave_shape)
    elif cfg.profile == 'roll_13deg':
        args.update(amplitude_rad=cfg.amplitude_rad, frequency_hz=cfg.frequency_hz, **sines)
    elif cfg.profile == 'sine':
        if cfg.components_dof:
            n = len(cfg.components_dof)
            phases = cfg.components_phase_rad or (0.0,) * n
            offsets = cfg.components_offset or (0.0,) * n
            comps = [dict(dof=d, amplitude=a, frequency_hz=f, phase_rad=p, offset=o)
                     for d, a, f, p, o in zip(cfg.components_dof, cfg.components_amplitude,
                                              cfg.components_frequency_hz, phases, offsets)]
            args.update(components=comps, **sines)
        else:
            linear = dof_index(cfg.dof) < 3
            args.update(dof=cfg.dof, frequency_hz=cfg.frequency_hz, phase_rad=cfg.phase_rad,
                        amplitude=cfg.amplitude_m if linear else cfg.amplitude_rad,
                        offset=cfg.offset_m if linear else cfg.offset_rad, **sines)
    elif cfg.profile == 'calibration':
        args.update(smooth_start=cfg.smooth_start)      # amplitudes and period: the model's
    else:
        args.update(waypoint_file=str(Path(cfg.waypoint_file).expanduser()))
    return cfg.profile, args


_BIG = 1.0e9


def _float(description: str, default: float, lo: float = -_BIG, hi: float = _BIG) -> Tuple:
    return (default, ParameterType.PARAMETER_DOUBLE, description,
            FloatingPointRange(from_value=lo, to_value=hi, step=0.0))


def _text(description: str, default: str) -> Tuple:
    return (default, ParameterType.PARAMETER_STRING, description, None)


def _array(description: str, kind: int, default: Optional[Sequence[Any]] = None) -> Tuple:
    return (None if default is None else list(default), kind, description, None)


_D_ARR, _S_ARR = ParameterType.PARAMETER_DOUBLE_ARRAY, ParameterType.PARAMETER_STRING_ARRAY

#: name -> (default, type, description with unit, range or None); all read-only.
_PARAMETERS: Dict[str, Tuple] = {
    'profile': _text(f'Profile name, one of: {", ".join(PROFILE_NAMES)}.', 'heave_300mm'),
    'amplitude_m': _float('heave_300mm peak heave; sine amplitude on x, y or z [m].', 0.30),
    'amplitude_rad': _float('roll_13deg amplitude; sine amplitude on roll, pitch or yaw [rad].',
                            math.radians(13.0)),
    'frequency_hz': _float('roll_13deg and single-sine frequency [Hz].', 0.25, 1e-6, 1e3),
    'cycles': _float('roll_13deg / sine duration: carrier cycles of the lowest frequency, ramps '
                     'included [1].', 4.0, 1e-6, 1e6),
    'ramp_cycles': _float('Envelope ramp in and out, in cycles of the lowest frequency [1].',
                          1.0, 0.0, 1e6),
    'smooth_start': (True, ParameterType.PARAMETER_BOOL,
                     'roll_13deg / sine: ramp the amplitude envelope in and out (no step).', None),
    'dof': _text(f'Single-sine DOF, one of: {", ".join(DOF_NAMES)}.', 'z'),
    'phase_rad': _float('Single-sine phase [rad].', 0.0),
    'offset_m': _float('Single-sine offset on x, y or z [m].', 0.0),
    'offset_rad': _float('Single-sine offset on roll, pitch or yaw [rad].', 0.0),
    'rise_s': _float('heave_300mm rise time and return time [s].', 2.0, 1e-3, 1e6),
    'hold_s': _float('heave_300mm hold time at the peak [s].', 2.0, 0.0, 1e6),
    'heave_shape': _text(f'heave_300mm smoothstep, one of: {", ".join(HEAVE_SHAPES)}.',
                         'quintic'),
    'components_dof': _array('Sum of sines: DOF of each component (overrides the single sine).',
                             _S_ARR),
    'components_amplitude': _array('Sum of sines: amplitudes [m or rad by DOF].', _D_ARR),
    'components_frequency_hz': _array('Sum of sines: frequencies [Hz].', _D_ARR),
    'components_phase_rad': _array('Sum of sines: phases [rad] (omit for zeros).', _D_ARR),
    'components_offset': _array('Sum of sines: offsets [m or rad by DOF] (omit for zeros).',
                                _D_ARR),
    'waypoint_file': _text('waypoints: CSV or YAML file of t_s + pose (docs/TRAJECTORY.md).', ''),
    'velocity_limits': _array('Per-DOF limits on |twist| (x, y, z [m/s], roll, pitch, yaw '
                              '[rad/s]).', _D_ARR, DEFAULT_VELOCITY_LIMITS),
    'acceleration_limits': _array('Per-DOF limits on |accel| (x, y, z [m/s^2], roll, pitch, yaw '
                                  '[rad/s^2]).', _D_ARR, DEFAULT_ACCELERATION_LIMITS),
    'limit_policy': _text('Waypoints over a limit: "scale" (uniform time stretch) or "refuse".',
                          'scale'),
    'workspace_margin_m': _float('Required clearance from each stroke end [m].', 0.0, 0.0, 1.0),
    'check_rate_hz': _float('Sampling rate of the limit and workspace checks [Hz].', 1000.0,
                            1.0, 1e6),
    'start_delay_s': _float('Initial hold at the neutral pose [s].', 0.5, 0.0, 1e6),
    'final_hold_s': _float('Hold of the final pose after the motion [s].', 1.0, 0.0, 1e6),
    'params_file': _text('Platform parameter YAML; empty = stewart_model default.', ''),
    'publish_rate_hz': _float('Demand rate in realtime mode [Hz].', 1000.0, 1e-3, 1e5),
    'timing_mode': _text('"lockstep": one demand per /clock tick; "realtime": timer.',
                         'lockstep'),
    'status_period_s': _float('Status period while RUNNING, profile time [s].', 0.1, 1e-3, 1e6),
    'wait_for_subscribers': (0, ParameterType.PARAMETER_INTEGER,
                             'lockstep: publish the first demand only once the demand topic has '
                             'this many subscribers (e.g. 2 = controller + recorder) [1].',
                             IntegerRange(from_value=0, to_value=100, step=1)),
}


class TrajectoryNode(Node):
    """Publishes a checked demand profile, one sample per tick (see the module docstring).

    Raises
    ------
    ProfileError, StewartError, rclpy.exceptions.ParameterException
        From the constructor, for invalid parameters (the message names the parameter).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        for name, (default, kind, description, rng) in _PARAMETERS.items():
            desc = ParameterDescriptor(name=name, type=kind, description=description,
                                       read_only=True)
            if isinstance(rng, FloatingPointRange):
                desc.floating_point_range = [rng]
            elif isinstance(rng, IntegerRange):
                desc.integer_range = [rng]
            value = Parameter.Type(kind) if default is None else default
            self.declare_parameter(name, value, desc)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.config = self._read_config()
        self.config.validate()
        params_path = self.config.params_file or str(default_params_path())
        self._platform = build_platform(load_params(params_path))
        self._neutral_height_m = self._platform.neutral_height_m

        self._demand_pub = self.create_publisher(PlatformMotion, topics.TOPIC_DEMAND,
                                                 topics.QOS_STREAM)
        self._status_pub = self.create_publisher(TrajectoryStatus, topics.TOPIC_TRAJECTORY_STATUS,
                                                 topics.QOS_STATUS)
        self._t0_ns: Optional[int] = None
        self._last_stamp_ns: Optional[int] = None
        self._last_demand: Optional[PlatformMotion] = None
        self._next_status_ns = 0
        self._state = TrajectoryStatus.STATE_WAITING
        self.profile: Optional[Profile] = None
        name, args = profile_arguments(self.config)
        try:
            self.profile = prepare_profile(name, self._platform, **args)
        except ProfileRefusedError as err:
            self._refuse(str(err))
            return
        self._duration_ns = int(round(self.profile.duration_s * 1e9))
        self._status_period_ns = int(round(self.config.status_period_s * 1e9))
        scale = (f', time-stretched x{self.profile.time_scale:.4g} to meet the limits'
                 if self.profile.time_scale != 1.0 else '')
        self.get_logger().info(
            f"profile '{name}' accepted: {self.profile.duration_s:.3f} s{scale}; "
            f'timing {self.config.timing_mode}, params {params_path}.')
        self._publish_status(0, 0.0, '')
        if self.config.timing_mode == 'lockstep':
            self._clock_sub = self.create_subscription(Clock, topics.TOPIC_CLOCK, self._on_clock,
                                                       topics.QOS_CLOCK)
        else:
            self._timer = self.create_timer(1.0 / self.config.publish_rate_hz, self._on_timer)

    # ---------------------------------------------------------------- parameters
    def _read_config(self) -> TrajectoryConfig:
        values: Dict[str, Any] = {}
        for name, (default, kind, _, _) in _PARAMETERS.items():
            try:
                value = self.get_parameter(name).value
            except ParameterUninitializedException:
                value = []
            if kind in (_D_ARR, _S_ARR):
                value = tuple(value)
            values[name] = value
        return TrajectoryConfig(**values)

    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        names = [p.name for p in params if p.name in _PARAMETERS]
        if names:
            return SetParametersResult(
                successful=False,
                reason=f'{", ".join(names)}: trajectory parameters are fixed once the profile is '
                       'checked; restart the node to change them.')
        return SetParametersResult(successful=True)

    # ---------------------------------------------------------------- streaming
    def _on_clock(self, msg: Clock) -> None:
        self._on_time(ns_from_stamp(msg.clock))

    def _on_timer(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns > 0:  # sim time not yet received: keep WAITING
            self._on_time(now_ns)

    def _on_time(self, stamp_ns: int) -> None:
        """Publish the demand for ``stamp_ns`` (re-send it for a repeated stamp)."""
        if self.profile is None:
            return
        if (self._last_demand is None and self.config.wait_for_subscribers > 0
                and self._demand_pub.get_subscription_count() < self.config.wait_for_subscribers):
            return  # not everyone listens yet: the plant re-publishes this tick, retry then
        if stamp_ns == self._last_stamp_ns and self._last_demand is not None:
            self._demand_pub.publish(self._last_demand)
            return
        if self._t0_ns is None or (self._last_stamp_ns is not None
                                   and stamp_ns < self._last_stamp_ns):
            if self._t0_ns is not None:
                self.get_logger().info(f'clock went back to {stamp_ns * 1e-9:.6f} s: the '
                                       'profile restarts (new episode).')
            self._t0_ns = stamp_ns
            self._state = TrajectoryStatus.STATE_WAITING
            self._next_status_ns = 0
        self._last_stamp_ns = stamp_ns
        elapsed_ns = stamp_ns - self._t0_ns
        elapsed_s = elapsed_ns * 1e-9
        pose, twist, accel = self.profile.sample(min(elapsed_s, self.profile.duration_s))
        msg = motion_to_msg(stamp_ns, pose, twist, accel, self._neutral_height_m)
        self._demand_pub.publish(msg)
        self._last_demand = msg
        state = (TrajectoryStatus.STATE_DONE if elapsed_ns >= self._duration_ns
                 else TrajectoryStatus.STATE_RUNNING)
        if state != self._state:
            self._state = state
            if state == TrajectoryStatus.STATE_DONE:
                self.get_logger().info(f'profile done at t = {elapsed_s:.3f} s; holding the '
                                       'final demand.')
            self._publish_status(stamp_ns, elapsed_s, '')
            self._next_status_ns = elapsed_ns + self._status_period_ns
        elif state == TrajectoryStatus.STATE_RUNNING and elapsed_ns >= self._next_status_ns:
            self._publish_status(stamp_ns, elapsed_s, '')
            self._next_status_ns = elapsed_ns + self._status_period_ns

    # ---------------------------------------------------------------- status
    def _refuse(self, reason: str) -> None:
        self._state = TrajectoryStatus.STATE_REFUSED
        self.get_logger().error(f'REFUSED: {reason}')
        self._publish_status(0, 0.0, reason)

    def _publish_status(self, stamp_ns: int, elapsed_s: float, message: str) -> None:
        msg = TrajectoryStatus()
        msg.header.stamp = stamp_from_ns(stamp_ns)
        msg.header.frame_id = topics.WORLD_FRAME
        msg.profile = self.config.profile
        msg.state = self._state
        msg.elapsed_s = float(min(elapsed_s, self.profile.duration_s) if self.profile else 0.0)
        msg.duration_s = float(self.profile.duration_s) if self.profile else 0.0
        msg.message = message
        self._status_pub.publish(msg)

    @property
    def state(self) -> int:
        """Current ``TrajectoryStatus.STATE_*``."""
        return self._state


def main(args: Optional[List[str]] = None) -> None:
    """Entry point of ``ros2 run stewart_sim trajectory``."""
    rclpy.init(args=args)
    node: Optional[TrajectoryNode] = None
    try:
        try:
            node = TrajectoryNode()
        except (StewartError, ParameterException) as err:
            get_logger(NODE_NAME).error(f'invalid parameters: {err}')
            sys.exit(EXIT_BAD_PARAMETERS)
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
