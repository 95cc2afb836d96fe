"""Trajectory node: streams a checked demand profile on /platform/demand.

Thin adapter: parameters are read once into a frozen :class:`TrajectoryConfig`, the profile is
built and checked (limits, leg strokes) before the first demand
(:mod:`stewart_sim.trajectory.profiles`), and
:class:`stewart_sim.trajectory.adapter.TrajectoryIO` turns it into messages (the same bytes
the in-process engine writes):

* ``timing_mode: lockstep`` (default): on each ``/clock`` tick of step k, the demands of every
  step up to ``k + lookahead_steps`` (never beyond ``end_time_s``), each stamped with its
  step's time — the demand is a function of simulated time only, so it is published ahead and
  the controller never waits for it on the critical path. A tick earlier than the last one
  starts a new episode (profile time restarts).
* ``timing_mode: realtime``: a timer at ``publish_rate_hz`` on the node clock (sim time when
  ``use_sim_time`` is true), stamped with the clock's time. Its start gate (the same
  ``wait_for_subscribers``, a ``/clock`` publisher and, with ``wait_for_plant_running``, a
  ``/plant/status`` saying ``running``: the controller's commands reach the plant) opens before
  the first demand, so profile time 0 is when every node is ready. With ``end_time_s`` no demand
  is published after that simulated time. The run ends at the first tick at or after
  ``end_time_s``, or when ``/plant/status`` says the plant finished its run, whichever comes
  first: rclpy takes ``/clock`` best effort, so the plant's last tick (its end time) may never
  arrive, and a trajectory waiting for it would never finish.

Both modes: a second publisher of ``/platform/demand`` or ``/clock`` is a conflict, logged and
reported (``/lockstep/report`` FAILED).

Profile time ``t = 0`` is the first tick seen. After the profile (including ``final_hold_s``) the
state is DONE and the final demand keeps being published. A profile that fails its checks is
REFUSED: the status names the first violating time and leg (or DOF), an error is logged, and no
demand is ever published; the node stays alive. Invalid parameters (e.g. an unknown profile
name) stop the node at start with exit code 2 and a one-line message.
"""
from __future__ import annotations

import stewart_ros.startup  # noqa: F401 - first: a stop while importing is a clean exit

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.parameter import Parameter

from stewart_interfaces.msg import LockstepReport, MessageBlock, PlatformMotion, TrajectoryStatus
from stewart_model import build_platform, default_params_path, load_params
from stewart_ros import topics
from stewart_ros.diagnostics import DiagnosticsPublisher, trajectory_statuses
from stewart_ros.lifecycle import AUTOSTART, ManagedNode, declare_or_read
from stewart_ros.lockstep import (REPORT_PERIOD_S, ClockFollower, ConflictWatch, LockstepReporter,
                                  RealtimeFollower, StartGate, conflict_grace_s,
                                  note_published, parse_subscriber_counts, publish_outputs,
                                  start_feed)
from stewart_ros.cpus import CPU_AFFINITY_PARAM, pin_process
from stewart_ros.blocks import (DEMAND_BLOCKS_PARAM, FEED_TOPICS_PARAM, encode_messages,
                                feed_topics)
from stewart_ros.node import log_to, run_node
from stewart_ros.params import Param
from stewart_ros.realtime import make_process_realtime
from stewart_ros.topics import LOOKAHEAD_STEPS
from stewart_sim.trajectory.profiles import (DEFAULT_ACCELERATION_LIMITS, DEFAULT_VELOCITY_LIMITS,
                                             DOF_NAMES, HEAVE_SHAPES, LIMIT_POLICIES,
                                             MOTION_PROFILE_NAMES, PROFILE_NAMES, Limits,
                                             ProfileError, ProfileRefusedError, dof_index,
                                             prepare_profile)
from stewart_sim.trajectory.adapter import TrajectoryIO, TrajectoryIOConfig, demand_block_due

__all__ = ['TIMING_MODES', 'PARAMETERS', 'TrajectoryConfig', 'TrajectoryNode', 'profile_arguments',
           'trajectory_config', 'make_trajectory_io', 'main']

TIMING_MODES: Tuple[str, ...] = ('lockstep', 'realtime')
NODE_NAME = 'trajectory'


@dataclass(frozen=True)
class TrajectoryConfig:
    """The node's parameters, read once (units and ranges in :data:`PARAMETERS`)."""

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
    motion_file: str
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
    step_rate_hz: float
    lookahead_steps: int
    end_time_s: float
    status_period_s: float
    wait_for_subscribers: Tuple[str, ...]
    stall_warning_s: float
    wait_for_plant_running: bool
    realtime_priority: int = 0
    record_feed_topics: Tuple[str, ...] = ()
    demand_blocks: bool = False
    cpu_affinity: Tuple[int, ...] = ()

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
        if self.profile in MOTION_PROFILE_NAMES and not self.motion_file:
            raise ProfileError(f"parameter motion_file: profile '{self.profile}' needs a motion "
                               'spec file (docs/MOTION.md).')


def profile_arguments(cfg: TrajectoryConfig) -> Tuple[str, Dict[str, Any]]:
    """Map the node's flat parameters to :func:`~stewart_sim.trajectory.profiles.prepare_profile`.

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
    elif cfg.profile in MOTION_PROFILE_NAMES:
        # Imported here: the motion package pulls in scipy.signal and scipy.interpolate (most of
        # a trajectory node's start-up and of the orchestrator's parameter check); only the
        # playback and washout profiles need them.
        from stewart_sim.motion.prepare import motion_builder

        args.update(motion_builder=motion_builder(cfg.profile,
                                                  _resolve_package_uri(cfg.motion_file)))
    else:
        args.update(waypoint_file=str(Path(cfg.waypoint_file).expanduser()))
    return cfg.profile, args


def _resolve_package_uri(path: str) -> Path:
    """``package://PKG/REL`` -> the installed share file (scenarios name their files so)."""
    prefix = 'package://'
    if not path.startswith(prefix):
        return Path(path).expanduser()
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    package, _, relative = path[len(prefix):].partition('/')
    try:
        return Path(get_package_share_directory(package)) / relative
    except PackageNotFoundError:
        raise ProfileError(f'parameter motion_file: no installed package {package!r} for '
                           f'{path}.') from None


_BIG = 1.0e9

#: Every parameter of the node (all read-only: the profile is checked once, before streaming).
PARAMETERS: Tuple[Param, ...] = (
    Param('profile', 'heave_300mm', '', 'profile name', choices=PROFILE_NAMES),
    Param('amplitude_m', 0.30, 'm', 'heave_300mm peak heave; sine amplitude on x, y or z',
          -_BIG, _BIG),
    Param('amplitude_rad', math.radians(13.0), 'rad', 'roll_13deg amplitude; sine amplitude on '
          'roll, pitch or yaw', -_BIG, _BIG),
    Param('frequency_hz', 0.25, 'Hz', 'roll_13deg and single-sine frequency', 1e-6, 1e3),
    Param('cycles', 4.0, '1', 'roll_13deg / sine duration: carrier cycles of the lowest '
          'frequency, ramps included', 1e-6, 1e6),
    Param('ramp_cycles', 1.0, '1', 'envelope ramp in and out, in cycles of the lowest '
          'frequency', 0.0, 1e6),
    Param('smooth_start', True, '', 'roll_13deg / sine: ramp the amplitude envelope in and out '
          '(no step)'),
    Param('dof', 'z', '', 'single-sine DOF', choices=DOF_NAMES),
    Param('phase_rad', 0.0, 'rad', 'single-sine phase', -_BIG, _BIG),
    Param('offset_m', 0.0, 'm', 'single-sine offset on x, y or z', -_BIG, _BIG),
    Param('offset_rad', 0.0, 'rad', 'single-sine offset on roll, pitch or yaw', -_BIG, _BIG),
    Param('rise_s', 2.0, 's', 'heave_300mm rise time and return time', 1e-3, 1e6),
    Param('hold_s', 2.0, 's', 'heave_300mm hold time at the peak', 0.0, 1e6),
    Param('heave_shape', 'quintic', '', 'heave_300mm smoothstep', choices=HEAVE_SHAPES),
    Param('components_dof', None, '', 'sum of sines: DOF of each component (overrides the '
          'single sine)', kind='str[]'),
    Param('components_amplitude', None, 'm or rad', 'sum of sines: amplitudes (by DOF)',
          kind='float[]'),
    Param('components_frequency_hz', None, 'Hz', 'sum of sines: frequencies', kind='float[]'),
    Param('components_phase_rad', None, 'rad', 'sum of sines: phases (omit for zeros)',
          kind='float[]'),
    Param('components_offset', None, 'm or rad', 'sum of sines: offsets (by DOF; omit for '
          'zeros)', kind='float[]'),
    Param('waypoint_file', '', '', 'waypoints: CSV or YAML file of t_s + pose '
          '(docs/TRAJECTORY.md)'),
    Param('motion_file', '', '', 'playback / washout: motion spec YAML (record or sea state, '
          'scaling, washout; docs/MOTION.md); package://PKG/PATH allowed'),
    Param('velocity_limits', list(DEFAULT_VELOCITY_LIMITS), 'm/s, rad/s', 'per-DOF limits on '
          '|twist| (x, y, z, roll, pitch, yaw)', 0.0, _BIG, length=6),
    Param('acceleration_limits', list(DEFAULT_ACCELERATION_LIMITS), 'm/s^2, rad/s^2', 'per-DOF '
          'limits on |accel| (x, y, z, roll, pitch, yaw)', 0.0, _BIG, length=6),
    Param('limit_policy', 'scale', '', 'waypoints over a limit: scale (uniform time stretch) or '
          'refuse', choices=LIMIT_POLICIES),
    Param('workspace_margin_m', 0.0, 'm', 'required clearance from each stroke end', 0.0, 1.0),
    Param('check_rate_hz', 1000.0, 'Hz', 'sampling rate of the limit and workspace checks',
          1.0, 1e6),
    Param('start_delay_s', 0.5, 's', 'initial hold at the neutral pose', 0.0, 1e6),
    Param('final_hold_s', 1.0, 's', 'hold of the final pose after the motion', 0.0, 1e6),
    Param('params_file', '', '', 'platform parameter YAML for the workspace check; empty = the '
          'stewart_model default'),
    Param('publish_rate_hz', 1000.0, 'Hz', 'realtime: demand rate', 1e-3, 1e5),
    Param('timing_mode', 'lockstep', '', 'lockstep: demands for the /clock steps, published '
          'ahead; realtime: on the /clock ticks (use_sim_time) or a wall timer',
          choices=TIMING_MODES),
    Param('step_rate_hz', 0.0, 'Hz', 'lockstep: the plant step rate (demands are stamped '
          'k / step_rate_hz); 0 = the platform file control.rate_hz', 0.0, 1e5),
    Param('lookahead_steps', LOOKAHEAD_STEPS, '1', 'lockstep: publish demands this many steps '
          'ahead of /clock (0 = only the tick\'s own)', 0, LOOKAHEAD_STEPS),
    Param('end_time_s', 0.0, 's', 'no demand after this simulated time (the end of the run); '
          '0 = no end', 0.0, 1e7),
    Param('status_period_s', 0.1, 's', 'status period while RUNNING, profile time', 1e-3, 1e6),
    Param('wait_for_subscribers', ['/platform/demand=controller'], '1', "start gate: "
          "'/topic=node+node' (or '/topic=N' subscribers) entries; no demand before those "
          'nodes subscribe each topic (another subscriber never opens it)', kind='str[]'),
    Param('wait_for_plant_running', False, '', 'realtime start gate: also wait until '
          '/plant/status says running (the commands reach the plant)'),
    Param('stall_warning_s', 2.0, 's', 'lockstep: report a wait for /clock longer than this '
          '(wall clock; reporting only)', 0.01, 3600.0),
    Param('realtime_priority', 0, '1', 'realtime: SCHED_FIFO priority (1-99) of every thread '
          'of the node (DDS receive, executor, publish) with its memory locked, as '
          'ros2_control does for its loop (stewart_ros.realtime); 0 = normal scheduling; '
          'refused -> one warning', 0, 99),
    FEED_TOPICS_PARAM,
    DEMAND_BLOCKS_PARAM,
    CPU_AFFINITY_PARAM,
)

#: What the node publishes (its reporter's counts, what it may feed the recorder).
PUBLISHED_TOPICS = (topics.TOPIC_DEMAND, topics.TOPIC_TRAJECTORY_STATUS)


def trajectory_config(values: Dict[str, Any]) -> TrajectoryConfig:
    """Build the config from validated parameter values (node or in-process engine)."""
    v: Dict[str, Any] = {k: (tuple(x) if isinstance(x, list) else x) for k, x in values.items()}
    parse_subscriber_counts(v['wait_for_subscribers'])
    v['record_feed_topics'] = feed_topics(v['record_feed_topics'], PUBLISHED_TOPICS)
    cfg = TrajectoryConfig(**v)
    cfg.validate()
    return cfg


def make_trajectory_io(cfg: TrajectoryConfig, log: Any) -> TrajectoryIO:
    """Build and check the profile, and its demand stream (the one place both engines do it).

    A profile that fails its checks gives a REFUSED stream (no demand ever), reported.
    """
    params = load_params(cfg.params_file or default_params_path())
    platform = build_platform(params)
    rate = cfg.step_rate_hz or float(params.control.rate_hz)
    io_cfg = TrajectoryIOConfig(
        profile_name=cfg.profile, dt_ns=int(round(1e9 / rate)),
        lookahead_steps=cfg.lookahead_steps if cfg.timing_mode == 'lockstep' else 0,
        status_period_ns=int(round(cfg.status_period_s * 1e9)),
        end_step=int(round(cfg.end_time_s * rate)) if cfg.timing_mode == 'lockstep' else 0)
    name, args = profile_arguments(cfg)
    try:
        profile = prepare_profile(name, platform, **args)
    except ProfileRefusedError as err:
        log('error', f'REFUSED: {err}')
        return TrajectoryIO(None, platform.neutral_height_m, io_cfg, log, str(err))
    scale = (f', time-stretched x{profile.time_scale:.4g} to meet the limits'
             if profile.time_scale != 1.0 else '')
    log('info', f"profile '{name}' accepted: {profile.duration_s:.3f} s{scale}; timing "
        f'{cfg.timing_mode}, params {cfg.params_file or default_params_path()}.')
    return TrajectoryIO(profile, platform.neutral_height_m, io_cfg, log)


class TrajectoryNode(ManagedNode):
    """Publishes a checked demand profile (see the module docstring).

    Life cycle (:mod:`stewart_ros.lifecycle`): configure reads and checks the parameters and
    the profile (a refused profile is reported and never streamed); activate opens the start
    gate and streams. ``autostart`` (default true) does both in the constructor.

    Raises
    ------
    ProfileError, StewartError
        From the constructor, for invalid parameters (the message names the parameter).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.start()

    @property
    def resumable(self) -> bool:  # type: ignore[override]
        """A realtime profile continues after deactivate + activate; lockstep cannot."""
        return self.config.timing_mode == 'realtime'

    def configure_node(self) -> None:
        """Read and check the parameters and the profile; create the publishers."""
        self.config = trajectory_config(declare_or_read(self, PARAMETERS))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.io = make_trajectory_io(self.config, self._log)
        self.profile = self.io.profile
        self._demand_pub = self.create_publisher(PlatformMotion,
                                                 topics.endpoint_name(topics.TOPIC_DEMAND),
                                                 topics.QOS_STREAM)
        self._status_pub = self.create_publisher(
            TrajectoryStatus, topics.endpoint_name(topics.TOPIC_TRAJECTORY_STATUS),
            topics.QOS_STATUS)
        self._pubs = {topics.TOPIC_DEMAND: self._demand_pub,
                      topics.TOPIC_TRAJECTORY_STATUS: self._status_pub}
        self._blocks_sent = 0
        self._block_rows: List[Any] = []    # demand rows not yet in a block
        self._block_through = -1            # newest step among them
        self._blocks_reach = -1             # newest step the controller got in a block
        if self.config.demand_blocks and self.config.timing_mode == 'lockstep':
            # The demands to the controller in blocks, every few ticks (_send_blocks).
            self._pubs[topics.TOPIC_DEMAND_BLOCKS] = self.create_publisher(
                MessageBlock, topics.endpoint_name(topics.TOPIC_DEMAND_BLOCKS),
                topics.QOS_BLOCKS)
        self.reporter = LockstepReporter(self, NODE_NAME, PUBLISHED_TOPICS,
                                         self.config.stall_warning_s,
                                         realtime=self.config.timing_mode == 'realtime')
        self.diagnostics = DiagnosticsPublisher(
            self, self.reporter, topics.TOPIC_TRAJECTORY_STATUS, TrajectoryStatus,
            trajectory_statuses, self.config.timing_mode)
        self.feed = start_feed(self, self.config.record_feed_topics if self.config.timing_mode
                               == 'lockstep' else (), self.reporter, self.io.config.dt_ns,
                               self._pubs)
        self.conflicts = ConflictWatch(self, {topics.TOPIC_DEMAND: 1, topics.TOPIC_CLOCK: 1},
                                       grace_s=conflict_grace_s(self.config.timing_mode))
        self.create_timer(REPORT_PERIOD_S, self._check_conflicts,
                          clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self._publish([(topics.TOPIC_TRAJECTORY_STATUS, self.io.status())])

    def activate_node(self) -> None:
        """Open the start gate and stream the profile (nothing for a refused one)."""
        pin_process(self.config.cpu_affinity, self._log, NODE_NAME)    # as the plant does
        if self.profile is None:
            return
        if self.config.timing_mode == 'lockstep':
            self._gate = StartGate(self, parse_subscriber_counts(self.config.wait_for_subscribers),
                                   inputs={topics.TOPIC_CLOCK: 'plant'}, reporter=self.reporter)
            if self.feed is not None:
                self.feed.hold_until(self._gate)
            self._ticks = ClockFollower(self, self._gate, self._pubs, self.reporter,
                                        self.io.config.dt_ns, self._answer_tick)
        else:
            self._gate = StartGate(self, parse_subscriber_counts(self.config.wait_for_subscribers),
                                   inputs={topics.TOPIC_CLOCK: 'plant'}, reporter=self.reporter)
            make_process_realtime(self.config.realtime_priority, self._log, NODE_NAME,
                                  self.config.publish_rate_hz)
            self._follower = RealtimeFollower(
                self, self._gate, self._pubs, self.reporter, self.io.config.dt_ns,
                self.config.publish_rate_hz, int(round(self.config.end_time_s * 1e9)),
                self.config.wait_for_plant_running, self.io.on_realtime_time, self._publish)

    def _log(self, level: str, text: str) -> None:
        log_to(self.get_logger(), level, text)

    def _publish(self, outputs: List[Tuple[str, bytes]]) -> None:
        publish_outputs(self.context, self._pubs, outputs, self.reporter)

    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        names = [p.name for p in params if p.name in {q.name for q in PARAMETERS}]
        if names:
            return SetParametersResult(
                successful=False,
                reason=f'{", ".join(names)}: trajectory parameters are fixed once the profile is '
                       'checked; restart the node to change them.')
        return SetParametersResult(successful=True)

    # ---------------------------------------------------------------- streaming
    def _answer_tick(self, stamp_ns: int) -> Optional[int]:
        tick_before = self.io.last_tick_ns
        demands = self.io.on_tick_rows(stamp_ns)
        self._publish_demands(demands.rows)
        self._publish(demands.statuses)
        if topics.TOPIC_DEMAND_BLOCKS in self._pubs and self.io.last_tick_ns != tick_before:
            self._send_blocks(demands.rows, tick_before)
        return self.io.last_step if self.io.finished else None

    def _publish_demands(self, rows: Any) -> None:
        """Publish each demand row, counted and fed to the recorder.

        Not sent when nothing subscribes to ``/platform/demand`` (a volatile topic: no reader
        could get it; the controller takes the blocks): a ROS tool that subscribes gets every
        demand from then on, as from any volatile publisher.
        """
        heard = self._demand_pub.get_subscription_count() > 0
        for row in rows:
            data = row.tobytes()
            if heard:
                self._demand_pub.publish(data)
            note_published(self.reporter, topics.TOPIC_DEMAND, data)

    def _send_blocks(self, rows: Any, tick_before: Optional[int]) -> None:
        """Hand the controller the demands of this tick in a block, once it needs them.

        Held while the controller has demands for at least half the look-ahead and one tick
        interval beyond this tick (:func:`demand_block_due`): a block every few ticks, fewer
        deliveries on the loop's cores; every demand still reaches the controller before its
        step's LegState (the next tick comes one interval later).
        """
        tick_ns = self.io.last_tick_ns
        assert tick_ns is not None
        dt = self.io.config.dt_ns
        if tick_before is not None and tick_ns < tick_before:
            self._flush_demand_block()        # a new episode: the old one's demands first
            self._blocks_reach = -1
        interval = (tick_ns - tick_before) // dt if tick_before is not None else 0
        if len(rows):
            self._block_rows.append(rows)
            self._block_through = self.io.last_step
        if self.io.finished or demand_block_due(self._blocks_reach, tick_ns // dt,
                                                self.io.config.lookahead_steps, interval):
            self._flush_demand_block()

    def _flush_demand_block(self) -> None:
        if not self._block_rows:
            return
        messages = [(topics.TOPIC_DEMAND, row.tobytes()) for rows in self._block_rows
                    for row in rows]
        block = encode_messages(NODE_NAME, self._blocks_sent, messages)
        publish_outputs(self.context, self._pubs, [(topics.TOPIC_DEMAND_BLOCKS, block)])
        self._blocks_sent += 1
        self._blocks_reach = self._block_through
        self._block_rows = []

    def _check_conflicts(self) -> None:
        if self.reporter.state == LockstepReport.STATE_FAILED:
            return
        text = self.conflicts.check()
        if text:
            self.reporter.counters['conflicts'] = 1
            self.io.message = text
            self._publish([(topics.TOPIC_TRAJECTORY_STATUS, self.io.status())])
            self.reporter.fail(f'trajectory: {text}')

    @property
    def state(self) -> int:
        """Current ``TrajectoryStatus.STATE_*``."""
        return self.io.state


def main(args: Optional[List[str]] = None) -> int:
    """Entry point of ``ros2 run stewart_sim trajectory``."""
    return run_node(TrajectoryNode, NODE_NAME, args, parameters=(*PARAMETERS, AUTOSTART))


if __name__ == '__main__':
    sys.exit(main())
