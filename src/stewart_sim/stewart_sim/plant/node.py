"""Plant simulator node: the "real machine" of the suite, on DDS.

Thin adapter: :class:`stewart_sim.plant.core.PlantCore` integrates the exact multibody model,
:class:`stewart_sim.plant.adapter.PlantIO` turns each step into messages (the same bytes the
in-process engine writes), this node decides *when* to step and publishes. Two timing modes:

``lockstep`` (default)
    Once its start gate is open (the controller subscribes ``/legs/state`` and the trajectory
    ``/clock`` -- by node name, so any start order works and a foreign subscriber opens
    nothing --, the command topic has a publisher), the node publishes step 0 and then, for
    each step k, waits for the ActuatorCurrents with ``step == k``, integrates
    ``[t_k, t_k + dt]`` and publishes step k+1. Nothing on the wall clock changes what is
    computed or published: a late controller is waited for (and reported on
    ``/lockstep/report`` after ``stall_warning_s``), never replaced. With
    ``recorder_window_steps`` > 0 the node also waits for the recorder's acknowledgements so
    no message can be lost under load. At ``end_time_s`` the run is finished (status
    ``finished``); further commands are ignored.
``realtime``
    Once its start gate is open (the same ``wait_for_subscribers`` entries) steps on the wall
    clock at ``rate_hz`` with a zero-order hold of the latest valid command, like a real
    machine. At a tick whose command has not come yet (none new since the step before) it
    gives the controller's answer up to ``command_grace_s`` more (at most half the period):
    a reply a little late is still this step's, not the next (the step's physics is the same
    whenever it runs in its period; only its LegState goes out that much later). A watchdog
    (wall clock) puts the plant in the safe state when no fresh valid command has arrived
    within ``watchdog_timeout_s``. Simulated time starts with the first valid command (before it
    the plant holds step 0), so a run's ``end_time_s`` counts from the moment every node is
    ready. The safe action is always applicable (within the current limit, slew-limited), so
    the plant never stops stepping; a live commander (a restarted controller) ends it with a
    bounded current slew: only :data:`HANDBACK_COMMANDS` fresh valid commands answering
    LegStates published after the trip hand control back, never a dead controller's queued
    ones. Reports the achieved rate and the period jitter, and counts *deadline misses*
    (steps that started more than one period after their slot) on ``/lockstep/report``. With
    ``end_time_s`` the stepping ends at that simulated time (status ``finished``).

Both modes: commands that are malformed, non-finite or beyond ``max_command_current_a`` are
rejected, counted and reported once per episode, never integrated. The drive's soft stroke
limits act on every command (``soft_limit_margin_m``). A second publisher of ``/clock``,
``/legs/state`` or ``/legs/currents``, or two different commands for one step, is a conflict:
logged, reported (``/plant/status`` message, ``/lockstep/report`` FAILED, which ends an
orchestrated run) and, in realtime, the drive holds (safe action) from then on.
"""
from __future__ import annotations

import stewart_ros.startup  # noqa: F401 - first: a stop while importing is a clean exit

import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg

from stewart_interfaces.msg import ActuatorCurrents, PlantStatus
from stewart_interfaces.srv import ResetPlant
from stewart_model import build_platform, default_params_path, load_params
from stewart_model.errors import StewartError
from stewart_ros import wire
from stewart_ros.diagnostics import DiagnosticsPublisher, plant_statuses
from stewart_ros.lifecycle import AUTOSTART, ManagedNode, declare_or_read
from stewart_ros.blocks import FEED_TOPICS_PARAM, feed_topics
from stewart_ros.cpus import CPU_AFFINITY_PARAM, pin_process
from stewart_ros.lockstep import (REPORT_PERIOD_S, ConflictWatch, LockstepReporter, StartGate,
                                  conflict_grace_s, note_published, parse_subscriber_counts,
                                  publish_outputs, start_feed)
from stewart_ros.node import log_to, run_node
from stewart_ros.params import Param, validate_changes
from stewart_ros.realtime import make_process_realtime, raise_thread_priority
from stewart_ros.steplock import StepLock
from stewart_ros.topics import (QOS_PROGRESS, QOS_STREAM_REALTIME_READER, SERVICE_RESET_PLANT,
                                SUITE_TOPICS, TOPIC_CLOCK, TOPIC_CURRENTS, TOPIC_JOINT_STATES,
                                TOPIC_LEG_STATE, TOPIC_MARKERS, TOPIC_PLANT_STATUS,
                                TOPIC_RECORDER_PROGRESS, TOPIC_TRACKER_POSE, TOPIC_TRUE_MOTION,
                                endpoint_name, message_class)
from stewart_sim.plant.core import (SAFE_ACTIONS, PlantCore, SafetyConfig, SensorConfig,
                                    SoftLimitConfig, load_compiled)
from stewart_sim.plant.adapter import PlantIO, PlantIOConfig
from stewart_sim.plant.tracker import PoseTracker, TrackerConfig

if TYPE_CHECKING:     # numba and rcl: imported by a lockstep node only (start-up, CLI help)
    from stewart_ros.hops import HopThread
    from stewart_sim.plant.hop_loop import PlantHops

__all__ = ['PlantNode', 'PlantNodeConfig', 'PARAMETERS', 'TIMING_MODES', 'INITIAL_STATES',
           'make_plant_io', 'plant_config', 'start_pose', 'load_hops', 'main']

TIMING_MODES = ('lockstep', 'realtime')
#: Realtime: fresh valid commands, stamped at or after a watchdog trip, that hand control back
#: (the last one of them is applied). Twice the depth of the plant's command reader queue
#: (QOS_STREAM_REALTIME_READER): a dead commander's queued commands never reach it.
HANDBACK_COMMANDS = 2 * QOS_STREAM_REALTIME_READER.depth
INITIAL_STATES = ('rest', 'equilibrium')
PUBLISHED_TOPICS = (TOPIC_CLOCK, TOPIC_LEG_STATE, TOPIC_JOINT_STATES, TOPIC_TRUE_MOTION,
                    TOPIC_MARKERS, TOPIC_PLANT_STATUS, TOPIC_TRACKER_POSE)

#: Every parameter of the node: name, default, unit, description, valid values.
PARAMETERS = (
    Param('params_file', '', '', 'platform parameter YAML (stewart_model format) the plant '
          'simulates, e.g. an as-built platform; empty = the installed default'),
    Param('timing_mode', 'lockstep', '', 'lockstep: step when the command of the step has '
          'arrived; realtime: step on the wall clock', choices=TIMING_MODES),
    Param('rate_hz', 1000.0, 'Hz', 'plant step rate; dt = 1/rate_hz', 10.0, 1.0e5),
    Param('substeps', 1, '1', 'RK4 substeps per step', 1, 100),
    Param('initial_pose', [0.0] * 6, 'm, rad', 'start pose at rest: x, y, heave z, roll, '
          'pitch, yaw', length=6),
    Param('encoder_counts_per_rev', 131072, '1', 'motor encoder counts per screw revolution; '
          '0 = ideal length sensor', 0, 1 << 30),
    Param('length_noise_m', 0.0, 'm', 'leg length noise (standard deviation)', 0.0, 0.01),
    Param('velocity_noise_m_s', 0.0, 'm/s', 'leg velocity noise (standard deviation)', 0.0,
          1.0),
    Param('force_noise_n', 0.0, 'N', 'axial force noise (standard deviation)', 0.0, 1.0e4),
    Param('seed', 0, '1', 'sensor noise seed (same seed, same run)', 0, 2**31 - 1),
    Param('max_command_current_a', 0.0, 'A', 'reject commands beyond this |current|; 0 = the '
          'actuator current limit', 0.0, 1.0e4),
    Param('monitor_rate_hz', 100.0, 'Hz', 'rate of /joint_states and /platform/true_motion in '
          'simulated time; 0 = every step (LegState is always every step)', 0.0, 1.0e5),
    Param('clock_rate_hz', 0.0, 'Hz', 'rate of /clock in simulated time (on the steps k with '
          'k % (rate_hz / clock_rate_hz) == 0); 0 = every step. A demand producer must then '
          'publish at least that many steps ahead (the trajectory\'s lookahead_steps): one '
          'that answers each tick with its own step stalls the loop', 0.0, 1.0e5),
    Param('marker_rate_hz', 30.0, 'Hz', 'MarkerArray rate in simulated time', 0.1, 1000.0),
    Param('status_period_s', 0.1, 's', 'lockstep: PlantStatus period in simulated time (plus '
          'one on each event)', 1.0e-3, 3600.0),
    Param('end_time_s', 0.0, 's', 'the run ends after the step at this simulated time (realtime: '
          'stepping stops there); 0 = run until stopped', 0.0, 1.0e7),
    Param('wait_for_subscribers', ['/legs/state=controller', '/clock=trajectory'], '1',
          "start gate: '/topic=node+node' (or '/topic=N' subscribers) entries, publish step 0 "
          '(realtime: start stepping) only once those nodes subscribe each topic (the '
          'orchestrator adds the recorder); another subscriber never opens it', kind='str[]'),
    Param('recorder_window_steps', 0, '1', 'lockstep: publish step k only once the recorder '
          'acknowledged step k - window on /recorder/progress, so nothing recorded is lost '
          'under load; 0 = no recorder in the loop', 0, 10**6),
    Param('stall_warning_s', 2.0, 's', 'lockstep: report a wait for a peer longer than this '
          '(wall clock; reporting only)', 0.01, 3600.0),
    Param('watchdog_timeout_s', 0.5, 's', 'realtime: safe state when no fresh valid command '
          'arrived for this long (wall clock)', 0.001, 60.0, read_only=False),
    Param('command_grace_s', 0.0005, 's', "realtime: at a tick with no command new since the "
          "step before, wait up to this long for the controller's answer before stepping (0 = "
          'step at the tick); at most half the period 1 / rate_hz', 0.0, 0.1),
    Param('safe_action', 'hold', '', 'realtime safe state: hold = the drive holds the lengths, '
          'zero = no current', choices=SAFE_ACTIONS, read_only=False),
    Param('status_rate_hz', 10.0, 'Hz', 'realtime: PlantStatus rate on the wall clock', 0.1,
          100.0),
    Param('realtime_priority', 0, '1', 'realtime: SCHED_FIFO priority (1-99) of the stepping '
          'thread, as ros2_control does for its loop, and one below it of every other thread '
          '(DDS receive, executor) with memory locked (stewart_ros.realtime); 0 = normal '
          'scheduling; refused -> a warning', 0, 99),
    Param('soft_limits', True, '', "the drive's soft stroke limits: brake a leg that would "
          'reach a stroke end and hold it at the soft limit, whatever the command'),
    Param('soft_limit_margin_m', 0.003, 'm', 'soft limits this far inside each stroke end', 0.0,
          0.1),
    Param('hold_slew_a_per_s', 1000.0, 'A/s', 'realtime: largest current change per second of '
          'the safe action, and while handing back to fresh commands after it', 1.0, 1.0e6),
    # Start in equilibrium and the simulated pose tracker (issue #12; stewart_sim.plant.tracker).
    Param('initial_state', 'rest', '', 'rest: start at rest at initial_pose; equilibrium: start '
          "at rest where the controller's servo settles for the demand initial_pose (the legs at "
          "the lengths the controller's platform, equilibrium_params_file, gives it)",
          choices=INITIAL_STATES),
    Param('equilibrium_params_file', '', '', 'initial_state equilibrium: platform YAML the '
          'controller servos with (its kinematics and encoder offsets; stewart-sim run passes '
          "the controller's); empty = the plant's own (then equilibrium = initial_pose)"),
    Param('tracker_rate_hz', 0.0, 'Hz', 'simulated pose tracker on /tracker/pose: rate in '
          'simulated time (every round(rate_hz / tracker_rate_hz) steps); 0 = no tracker',
          0.0, 1.0e5),
    Param('tracker_noise_m', 0.0, 'm', 'tracker position noise per world axis (standard '
          'deviation)', 0.0, 0.01),
    Param('tracker_noise_rad', 0.0, 'rad', 'tracker orientation noise: a small rotation about '
          'each world axis (standard deviation); the tracker draws from its own stream of seed',
          0.0, 0.1),
    FEED_TOPICS_PARAM,
    CPU_AFFINITY_PARAM,
    Param('compiled_hops', True, '', 'lockstep: take, step and answer the plain steps (no '
          'event, no output but the LegState) in compiled code, in a thread of the node '
          '(stewart_ros.hops); false = every step through the Python path. The messages are '
          'the same either way'),
)


@dataclass(frozen=True)
class PlantNodeConfig:
    """The node's parameters, read once at start (units in :data:`PARAMETERS`)."""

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
    max_command_current_a: float
    monitor_rate_hz: float
    clock_rate_hz: float
    marker_rate_hz: float
    status_period_s: float
    end_time_s: float
    wait_for_subscribers: tuple[str, ...]
    recorder_window_steps: int
    stall_warning_s: float
    watchdog_timeout_s: float
    safe_action: str
    status_rate_hz: float
    realtime_priority: int
    soft_limits: bool
    soft_limit_margin_m: float
    hold_slew_a_per_s: float
    initial_state: str = 'rest'
    equilibrium_params_file: str = ''
    tracker_rate_hz: float = 0.0
    tracker_noise_m: float = 0.0
    tracker_noise_rad: float = 0.0
    command_grace_s: float = 0.0005
    record_feed_topics: tuple[str, ...] = ()
    cpu_affinity: tuple[int, ...] = ()
    compiled_hops: bool = True


def plant_config(values: dict[str, Any]) -> PlantNodeConfig:
    """Build the config from validated parameter values (node or in-process engine)."""
    v = dict(values)
    v['initial_pose'] = tuple(v['initial_pose'])
    v['wait_for_subscribers'] = tuple(v['wait_for_subscribers'])
    parse_subscriber_counts(v['wait_for_subscribers'])
    v['record_feed_topics'] = feed_topics(v['record_feed_topics'], PUBLISHED_TOPICS)
    v['cpu_affinity'] = tuple(v.get('cpu_affinity') or ())
    return PlantNodeConfig(**v)


def _every(rate_hz: float, step_rate_hz: float) -> int:
    return 1 if rate_hz <= 0.0 else max(1, int(round(step_rate_hz / rate_hz)))


def start_pose(cfg: PlantNodeConfig, platform: Any) -> tuple[float, ...]:
    """Return the pose the plant starts at (at rest).

    ``rest``: ``initial_pose``. ``equilibrium``: where the closed loop settles for the demand
    ``initial_pose`` -- the controller's PID has integral action, so it drives its length
    estimate (encoder reading minus *its* offsets) to *its* inverse kinematics of the demand
    whatever the load; the true legs then have ``l = IK_ctrl(q) + o_ctrl - o_plant`` and the
    platform sits at ``FK_plant(l)`` (:func:`stewart_model.asbuilt.static_pose_error`). With
    the same platform on both sides that is ``initial_pose`` itself.
    """
    if cfg.initial_state == 'rest':
        return cfg.initial_pose
    from stewart_model.asbuilt import static_pose_error

    from stewart_model import params_to_dict

    controller = (build_platform(load_params(cfg.equilibrium_params_file))
                  if cfg.equilibrium_params_file else platform)
    if params_to_dict(controller.params) == params_to_dict(platform.params):
        return cfg.initial_pose       # exactly, not FK(IK(q)) to rounding: the same run as rest
    demand = np.asarray(cfg.initial_pose, dtype=float)
    try:
        error = static_pose_error(platform, controller, demand)
    except StewartError as err:
        raise StewartError(f'initial_state equilibrium: no equilibrium pose for the demand '
                           f'{demand.tolist()}: {err}') from None
    return tuple(float(x) for x in demand + error)


def make_plant_io(cfg: PlantNodeConfig, log: Any) -> PlantIO:
    """Build the plant core and its messages from the config (the one place both engines do)."""
    params = load_params(cfg.params_file or default_params_path())
    platform = build_platform(params)
    limit = cfg.max_command_current_a or params.actuator.current_limit_a
    core = PlantCore(
        platform, dt_s=1.0 / cfg.rate_hz, substeps=cfg.substeps,
        sensor=SensorConfig(cfg.encoder_counts_per_rev, cfg.length_noise_m,
                            cfg.velocity_noise_m_s, cfg.force_noise_n, cfg.seed),
        safety=SafetyConfig(max_command_current_a=limit * (1.0 + 1e-9),
                            safe_action=cfg.safe_action,
                            hold_kp_a_per_m=params.control.kp_a_per_m,
                            hold_kd_a_s_per_m=params.control.kd_a_s_per_m,
                            current_limit_a=params.actuator.current_limit_a,
                            hold_slew_a_per_s=cfg.hold_slew_a_per_s,
                            soft_limits=SoftLimitConfig(enabled=cfg.soft_limits,
                                                        margin_m=cfg.soft_limit_margin_m)),
        initial_pose=start_pose(cfg, platform))
    io_cfg = PlantIOConfig(
        timing_mode=cfg.timing_mode, monitor_every=_every(cfg.monitor_rate_hz, cfg.rate_hz),
        clock_every=_every(cfg.clock_rate_hz, cfg.rate_hz),
        marker_every=_every(cfg.marker_rate_hz, cfg.rate_hz),
        status_every=max(1, int(round(cfg.status_period_s * cfg.rate_hz))),
        end_step=int(round(cfg.end_time_s * cfg.rate_hz)))
    tracker = None
    if cfg.tracker_rate_hz > 0.0:
        tracker = PoseTracker(TrackerConfig(cfg.tracker_rate_hz, cfg.tracker_noise_m,
                                            cfg.tracker_noise_rad, cfg.seed), cfg.rate_hz,
                              platform.neutral_height_m)
    return PlantIO(core, io_cfg, log, tracker)


class PlantNode(ManagedNode):
    """ROS 2 managed node around :class:`PlantIO`; see the module docstring.

    Life cycle (:mod:`stewart_ros.lifecycle`): configure reads and checks the parameters and
    the platform file, builds the plant and its kernels and the publishers; activate opens the
    start gate and steps. ``autostart`` (default true) does both in the constructor.
    """

    # Set by _setup_lockstep / _setup_realtime and cleared by a reset (declared here, once).
    _pending: list[tuple[str, bytes]] | None        # lockstep: held for the recorder window
    _last_cmd_wall: float | None                    # realtime: arrival of the latest command
    _latest_cmd: np.ndarray | None                  # realtime: the latest command's currents

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('plant', **kwargs)
        self._running = False
        self._thread: threading.Thread | None = None
        self.start()

    @property
    def resumable(self) -> bool:  # type: ignore[override]
        """A realtime plant continues after deactivate + activate; a lockstep run cannot."""
        return self.cfg.timing_mode == 'realtime'

    def configure_node(self) -> None:
        """Read and check the parameters; build the plant, its publishers and services."""
        self.cfg = plant_config(declare_or_read(self, PARAMETERS))
        self.io = make_plant_io(self.cfg, self._log)
        self.core = self.io.core
        self.platform = self.core.platform
        # The stepping thread's lock, and the condition it waits on for a late command; the
        # executor's callbacks take it with for_callback() and go first (stewart_ros.steplock:
        # a loop behind schedule would otherwise keep it from them for seconds).
        self._lock = StepLock()
        self._pubs = {t: self.create_publisher(message_class(SUITE_TOPICS[t].msgtype),
                                               endpoint_name(t), SUITE_TOPICS[t].qos)
                      for t in PUBLISHED_TOPICS}
        self.pub_status = self._pubs[TOPIC_PLANT_STATUS]
        self.reporter = LockstepReporter(self, 'plant', PUBLISHED_TOPICS,
                                         self.cfg.stall_warning_s,
                                         realtime=self.cfg.timing_mode == 'realtime')
        self.diagnostics = DiagnosticsPublisher(self, self.reporter, TOPIC_PLANT_STATUS,
                                                PlantStatus, plant_statuses,
                                                self.cfg.timing_mode)
        #: Lockstep's compiled hops (None: every step through the Python path).
        self._hops: PlantHops | None = None
        self._hop_thread: HopThread | None = None
        if self.cfg.compiled_hops and self.cfg.timing_mode == 'lockstep':
            from stewart_sim.plant.hop_loop import PlantHops

            self._hops = PlantHops(self.io)
            self._hops.load()
            # The command reader now, not at activation: the controller's gate waits for it.
            self._hops.attach(self, self._pubs[TOPIC_LEG_STATE], self._lock)
        self.feed = start_feed(self, self.cfg.record_feed_topics if self.cfg.timing_mode ==
                               'lockstep' else (), self.reporter,
                               int(round(1e9 / self.cfg.rate_hz)), self._pubs,
                               lock=self._lock if self._hops is not None else None)
        self.conflicts = ConflictWatch(self, {TOPIC_CLOCK: 1, TOPIC_LEG_STATE: 1,
                                              TOPIC_CURRENTS: 1}, grace_s=conflict_grace_s(
                                                  self.cfg.timing_mode))
        self._conflict_reported = False
        self.create_timer(REPORT_PERIOD_S, self._check_conflicts,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_service(ResetPlant, endpoint_name(SERVICE_RESET_PLANT), self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.realtime_priority_granted = False     # set by the stepping thread if granted
        self.late_commands = 0                     # realtime: commands older than the watchdog
        self._publish([(TOPIC_PLANT_STATUS, self.io.status())])
        self.get_logger().info(
            f'plant ready: {self.cfg.timing_mode}, {self.cfg.rate_hz:g} Hz'
            + (f', ends at {self.cfg.end_time_s:g} s' if self.cfg.end_time_s else '')
            + f', params {self.cfg.params_file or default_params_path()}')

    def activate_node(self) -> None:
        """Open the start gate and step (lockstep or on the wall clock)."""
        # Here, not at configure: the compiled code loads there on any CPU, beside the
        # controller's (stewart_ros.cpus).
        pin_process(self.cfg.cpu_affinity, self._log, 'plant')
        self._running = True
        if self.cfg.timing_mode == 'lockstep':
            self._setup_lockstep()
        else:
            self._setup_realtime()

    def stop_node(self) -> None:
        """Stop the stepping thread (deactivate, shutdown, destroy)."""
        self._running = False
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=1.0)
        hop_thread = getattr(self, '_hop_thread', None)
        if hop_thread is not None and hop_thread.stop():
            self._hop_thread = None            # else kept: its port may still be in use

    def cleanup_node(self) -> None:
        """Release the hops' port and companion node (made by configure)."""
        hops = getattr(self, '_hops', None)
        if hops is not None and getattr(self, '_hop_thread', None) is None:
            hops.close()

    # -- shared -------------------------------------------------------------------------------
    def _log(self, level: str, text: str) -> None:
        log_to(self.get_logger(), level, text)

    def _publish(self, outputs: list[tuple[str, bytes]]) -> None:
        publish_outputs(self.context, self._pubs, outputs, self.reporter)

    def _check_conflicts(self) -> None:
        """Graph and content checks for another commander or plant (module docstring)."""
        text = self.conflicts.check() or self.io.conflict
        if not text or self._conflict_reported:
            return
        self._conflict_reported = True
        with self._lock.for_callback():
            self.reporter.counters['conflicts'] = 1
            if not self.io.conflict:
                self.io.conflict = text
                self.io.message = text
                self.get_logger().error(text)
            if self.cfg.timing_mode == 'realtime' and not self._safe:
                self._enter_safe(f'conflicting commanders: {text}')
            self._publish([(TOPIC_PLANT_STATUS, self.io.status())])
        self.reporter.fail(f'plant: {text}')

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        result = validate_changes(PARAMETERS, params)
        if not result.successful:
            return result
        for p in params:
            if p.name == 'safe_action':
                self.core.safety = replace(self.core.safety, safe_action=p.value)
                self.cfg = replace(self.cfg, safe_action=p.value)
            elif p.name == 'watchdog_timeout_s':
                self.cfg = replace(self.cfg, watchdog_timeout_s=float(p.value))
        return SetParametersResult(successful=True)

    def _on_reset(self, request: ResetPlant.Request,
                  response: ResetPlant.Response) -> ResetPlant.Response:
        pose = np.zeros(6) if request.neutral else np.asarray(request.pose, dtype=float)
        with self._lock.for_callback():
            try:
                self.io.reset(pose)
            except (StewartError, ValueError) as err:
                response.success, response.message = False, f'reset refused: {err}'
                return response
            if getattr(self, '_safe', False):
                self._safe = False
                self.core.clear_hold()
            self._last_cmd_wall = None
            self._latest_cmd = None
            self._pending = None
            self._steps_at_status, self._wall_at_status = 0, time.monotonic()
            if self._gate.is_open:
                self._publish(self.io.outputs(status=True))
        response.success = True
        response.message = (f'reset to pose {[round(float(x), 6) for x in pose]} at rest, '
                            't = 0')
        self.get_logger().info(response.message)
        return response

    # -- lockstep -----------------------------------------------------------------------------
    def _setup_lockstep(self) -> None:
        self._gate = StartGate(self, parse_subscriber_counts(self.cfg.wait_for_subscribers),
                               inputs={TOPIC_CURRENTS: 'controller'}, reporter=self.reporter)
        if self.feed is not None:
            self.feed.hold_until(self._gate)
        self._pending = None   # held for the recorder window
        #: The recorder's newest acknowledged stamp [ns] (an array: the compiled hops read it
        #: while the executor's callback writes it).
        self._acked = np.full(1, -1, dtype=np.int64)
        self._window_ns = self.cfg.recorder_window_steps * self.io._dt_ns
        if self._hops is None:
            self.create_subscription(ActuatorCurrents, endpoint_name(TOPIC_CURRENTS),
                                     self._on_lockstep_command,
                                     SUITE_TOPICS[TOPIC_CURRENTS].qos, raw=True)
        else:
            from stewart_ros.hops import HopThread

            self._hop_thread = HopThread('plant hops', self._lock, self._hop_round,
                                         self._hops_failed)
        if self.cfg.recorder_window_steps > 0:
            self.create_subscription(ClockMsg, endpoint_name(TOPIC_RECORDER_PROGRESS),
                                     self._on_recorder_ack, QOS_PROGRESS, raw=True)
        self._gate_timer = self.create_timer(0.05, self._on_gate, clock=self._steady)
        if self._hop_thread is not None:
            self._hop_thread.start()

    def _on_gate(self) -> None:
        with self._lock.for_callback():
            if self._gate.check(self._pubs):
                self._gate_timer.cancel()
                self._emit(self.io.outputs())

    def _emit(self, outputs: list[tuple[str, bytes]]) -> None:
        """Publish a step's outputs, unless the recorder is more than a window behind."""
        if self._window_ns and self.io.stamp_ns - self._window_ns > self._acked[0]:
            self._pending = outputs
            self.reporter.step, self.reporter.stamp_ns = self.io.step_index, self.io.stamp_ns
            self.reporter.waiting_for = (f'{TOPIC_RECORDER_PROGRESS} >= step '
                                         f'{self.io.step_index - self.cfg.recorder_window_steps} '
                                         '(recorder)')
            self.reporter.peer = 'recorder'
            return
        self._pending = None
        self._publish(outputs)
        self._note_step()

    def _note_step(self) -> None:
        """Tell the reporter the step whose outputs are out, and what the plant waits for."""
        r = self.reporter
        r.step, r.stamp_ns = self.io.step_index, self.io.stamp_ns
        if self.io.finished:
            r.waiting_for, r.peer = '', ''
            r.finish(self.io.message)
        else:
            r.waiting_for, r.peer = f'{TOPIC_CURRENTS} step {self.io.step_index} (controller)', \
                'controller'

    def _on_recorder_ack(self, data: bytes) -> None:
        try:
            stamp_ns = wire.decode_clock(data)
        except wire.WireError as err:
            with self._lock.for_callback():
                self.io.event('ack', f'malformed recorder acknowledgement ignored: {err}')
            return
        self._acked[0] = max(int(self._acked[0]), stamp_ns)
        if self._hops is not None:
            # The hop thread emits a held step itself (_hop_round); a compiled run reads the
            # acknowledgement as it goes, so it is not stopped for it. Written before
            # _pending is read here, and _pending set before the thread reads the
            # acknowledgement again: one of the two sees the other.
            if self._pending is not None:
                self._hops.wake()
            return
        self._emit_if_acknowledged()

    def _emit_if_acknowledged(self) -> None:
        """Publish the held step once the recorder's window lets it out."""
        if self._pending is not None and \
                self.io.stamp_ns - self._window_ns <= self._acked[0]:
            self._emit(self._pending)

    # -- lockstep: compiled hops (stewart_sim.plant.hop_loop) ---------------------------------
    def _hop_round(self) -> None:
        """One round of the hop thread, under the lock: a compiled run, or one command.

        Compiled only while the adapter would do nothing but step (``PlantIO.hop_ready``),
        the start gate is open and no step waits for the recorder; every other command goes
        to :meth:`_on_lockstep_command` as the executor would hand it over.
        """
        from stewart_sim.plant import hop_loop

        hops, io = self._hops, self.io
        assert hops is not None and hops.port is not None
        self._emit_if_acknowledged()
        if not (self._gate.is_open and self._pending is None and io.hop_ready):
            length = hops.port.take()
            if length != 0:
                self._on_hop_message(length)
            return
        k = io.step_index
        run = hops.run(io.next_output_step(k) - k, self._window_ns, self._acked)
        held = run.why in (hop_loop.RUN_WINDOW, hop_loop.RUN_UNSENT)
        for data in hops.published(run.done - held):
            note_published(self.reporter, TOPIC_LEG_STATE, data)
        self.reporter.counters['compiled_steps'] = hops.steps
        hop_loop.count_run(self.reporter.counters, run.why, hop_loop.PLANT_RUN_NAMES)
        if run.why == hop_loop.RUN_WINDOW:
            self._emit(io.outputs())               # held for the recorder, as the Python path
        elif run.why == hop_loop.RUN_UNSENT:
            self._hop_unsent(run.length)
        elif run.done:
            self._publish(io.outputs()[1:])        # [0]: the LegState, published by the run
            self._note_step()
        if run.why in (hop_loop.RUN_HANDBACK, hop_loop.RUN_ERROR):
            self._on_hop_message(run.length)

    def _on_hop_message(self, length: int) -> None:
        """Hand a command the hops did not take to the Python path (or fail on rcl's error)."""
        assert self._hops is not None and self._hops.port is not None
        data = self._hops.port.handed_over(length, self.context.ok())
        if data is not None:
            self._on_lockstep_command(data)

    def _hop_unsent(self, code: int) -> None:
        """Raise for a LegState not published, unless the context is going down."""
        if self.context.ok():
            raise StewartError(f'publishing {TOPIC_LEG_STATE} failed (rcl return code {code})')

    def _hops_failed(self, text: str) -> None:
        """Fail the run: the hop thread ended on an error (a lost step is a lost run)."""
        self.get_logger().error(f'lockstep stopped: {text}')
        self.reporter.fail(f'plant: {text}')

    def _on_lockstep_command(self, data: bytes) -> None:
        if not self._gate.is_open or self._pending is not None:
            # Before step 0 is out, or while the outputs of this step wait for the recorder,
            # no command can be for this step: the controller has not seen it.
            self.io.event('early', 'a command arrived before the plant published its step; '
                          'ignored (another controller on this ROS_DOMAIN_ID?)')
            return
        # The publisher is unknown here (no MessageInfo with the EventsExecutor): rejection
        # episodes end when quiet (PlantIO._reject).
        applied, outputs = self.io.on_lockstep_command(data)
        if applied:
            self._emit(outputs)
        else:
            self._publish(outputs)

    # -- realtime -----------------------------------------------------------------------------
    def _setup_realtime(self) -> None:
        # Outputs matched (the controller and the recorder get step 0); no command is needed to
        # start: until the first one the drive holds.
        self._gate = StartGate(self, parse_subscriber_counts(self.cfg.wait_for_subscribers),
                               reporter=self.reporter)
        self._safe = False
        self._trip_stamp_ns = 0
        self._handback_count = 0
        self._last_cmd_wall = None
        self._latest_cmd = None
        self._periods: deque[float] = deque(maxlen=20000)
        self._steps_at_status = 0
        self._wall_at_status = time.monotonic()
        self.deadline_misses = 0
        # Steps that applied a command new since the step before (the controller answered in
        # time), and steps commanded at all (a held command within the watchdog timeout).
        self._commands_taken = self._commands_applied = 0
        self.reporter.counters.update(deadline_misses=0, watchdog_trips=0, rejected_commands=0,
                                      fresh_command_steps=0, commanded_steps=0,
                                      grace_waits=0, grace_answered=0)
        self.create_subscription(ActuatorCurrents, endpoint_name(TOPIC_CURRENTS),
                                 self._on_realtime_command,
                                 QOS_STREAM_REALTIME_READER, raw=True)
        self.create_timer(1.0 / self.cfg.status_rate_hz, self._publish_realtime_status,
                          clock=self._steady)
        if self.cfg.realtime_priority > 0:
            # The receive path (DDS threads, the executor that takes the commands) one below
            # the stepping thread, which raises itself to realtime_priority when it starts.
            make_process_realtime(max(1, self.cfg.realtime_priority - 1), self._log, 'plant',
                                  self.cfg.rate_hz)
        self._thread = threading.Thread(target=self._realtime_loop, daemon=True)
        self._stepping_started = False
        self._gate_timer = self.create_timer(0.05, self._on_realtime_gate, clock=self._steady)

    def _on_realtime_gate(self) -> None:
        if self._gate.check(self._pubs):
            self._gate_timer.cancel()
            with self._lock.for_callback():
                self._publish(self.io.outputs())
            self.reporter.waiting_for = f'{TOPIC_CURRENTS}: the first command (controller)'

    def _on_realtime_command(self, data: bytes) -> None:
        thread = self._thread
        assert thread is not None       # created by _setup_realtime, before any command
        with self._lock.for_callback():
            if self.io.finished or not self._gate.is_open:
                return
            cmd, outputs = self.io.on_realtime_command(data)
            self._publish(outputs)
            if cmd is not None and not self.io.conflict:
                if not self._fresh_command(cmd):
                    return
                self._latest_cmd, self._last_cmd_wall = cmd.total_a, time.monotonic()
                self._commands_taken += 1
                self._lock.notify()              # a stepping thread in its command grace
                if not self._stepping_started and self._running:
                    # Simulated time starts with the first command: every node is ready.
                    # Once: a command arriving after the thread ended (the context shutting
                    # down) must not start it again.
                    self._stepping_started = True
                    self.reporter.waiting_for = ''
                    thread.start()
            self.reporter.counters['rejected_commands'] = self.io.rejected

    def _fresh_command(self, cmd: wire.Currents) -> bool:
        """Return True when a valid command may keep (or hand back) control; count it if not.

        Not fresh: a command answering a LegState older than the watchdog timeout (delivered
        late: a starved executor, a dead controller's queue). In the safe state, also a command
        that answers a LegState published before the trip (a dead commander's queue), and the
        first :data:`HANDBACK_COMMANDS` after it: only a commander that keeps answering the
        plant's steps after the trip -- more commands than a reader's queue holds -- is alive,
        and hands control back. (A zero stamp is unset, as in ROS: a hand-made command is
        judged by its arrival, and the count, alone.)
        """
        stamped = cmd.stamp_ns > 0
        age_s = (self.io.stamp_ns - cmd.stamp_ns) * 1e-9
        if stamped and self._stepping_started and age_s > self.cfg.watchdog_timeout_s:
            why = (f'command answers a LegState {age_s:.3f} s old (> watchdog_timeout_s '
                   f'{self.cfg.watchdog_timeout_s:g} s): not fresh, the safe state holds')
        elif self._safe and stamped and cmd.stamp_ns < self._trip_stamp_ns:
            why = (f'command answers a LegState stamped {cmd.stamp_ns} ns, before the trip at '
                   f'{self._trip_stamp_ns} ns (a dead commander\'s queue?): the safe state holds')
        elif self._safe and self._handback_count < HANDBACK_COMMANDS - 1:
            self._handback_count += 1      # a live commander's first commands after the trip
            return False
        else:
            return True
        self.late_commands += 1
        self.reporter.counters['late_commands'] = self.late_commands
        if self._safe:
            # Say why the safe state holds although commands arrive (once per safe-state
            # episode; while running they are only counted).
            self.io.event('late', why, 'warn')
        return False

    def _enter_safe(self, why: str) -> None:
        if not self._safe:
            self._safe = True
            # Only a command answering a LegState from now on can hand control back.
            self._trip_stamp_ns = self.io.stamp_ns
            self._handback_count = 0
            self.io.watchdog_trips += 1
            self.reporter.counters['watchdog_trips'] = self.io.watchdog_trips
            self.io.mode = PlantStatus.MODE_SAFE_STATE
            self.io.forget_commands()
            self.io.event('safe', f'entering safe state ({self.cfg.safe_action}): {why}',
                          'error')
            self._publish([(TOPIC_PLANT_STATUS, self.io.status())])

    def _leave_safe(self) -> None:
        if self._safe:
            self._safe = False
            self.core.clear_hold()             # and hand back with a bounded current slew
            self.io.mode = PlantStatus.MODE_RUNNING
            self.io.message = 'fresh valid command: left the safe state'
            self.get_logger().info(self.io.message)
            self._publish([(TOPIC_PLANT_STATUS, self.io.status())])
            self.io.end_episodes()
        else:
            self.io.end_episodes(rejections=False)  # rejections end per publisher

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
            now = time.monotonic()
            late = now - next_wall
            if late > period:
                # This step started more than a period after its slot: a missed deadline.
                # Far behind, re-anchor instead of bursting to catch up.
                self.deadline_misses += 1
                if late > 10 * period:
                    next_wall = now
            # A callback waiting for the lock goes first (bounded: the step keeps its slot).
            self._lock.yield_to_waiters(now + 0.5 * period)
            with self._lock:
                self._await_command()
                self.reporter.counters['deadline_misses'] = self.deadline_misses
                self._periods.append(now - last_wall)
                last_wall = now
                fresh = (self._last_cmd_wall is not None and not self.io.conflict
                         and now - self._last_cmd_wall <= self.cfg.watchdog_timeout_s)
                if fresh:
                    self._leave_safe()
                    currents = self._latest_cmd
                    self._count_command()
                else:
                    if self._last_cmd_wall is not None or self.io.conflict:
                        self._enter_safe(self.io.conflict or
                                         f'no fresh valid command for '
                                         f'{self.cfg.watchdog_timeout_s:g} s')
                    currents = None             # the safe action (waiting: the drive holds)
                try:
                    self._publish(self.io.realtime_step(currents))
                except (StewartError, ValueError) as err:
                    # Not expected (the safe action is always applicable): keep stepping with
                    # the safe action and say why, never stop the clock.
                    self.io.event('step', f'step failed: {err}; safe action', 'error')
                    self._enter_safe(f'step failed: {err}')
                    self._latest_cmd = None
                    try:
                        self._publish(self.io.realtime_step(None))
                    except (StewartError, ValueError):
                        pass
                except Exception:  # noqa: BLE001 - publishing while the context shuts down
                    if self._running and rclpy.ok(context=self.context):
                        raise
                    return
                if self.io.finished:
                    r = self.reporter
                    r.step, r.stamp_ns = self.io.step_index, self.io.stamp_ns
                    r.finish(self.io.message)
                    return

    def _await_command(self) -> None:
        """Wait up to ``command_grace_s`` for a command new since the step before (lock held).

        Never more than half the period (the step must still start in its slot, whatever the
        rate), nor in the safe state (no commander to wait for). Counted: ``grace_waits``
        (ticks that waited), ``grace_answered`` (a command came).
        """
        grace = min(self.cfg.command_grace_s, 0.5 / self.cfg.rate_hz)
        if grace <= 0.0 or self._safe or self._commands_taken != self._commands_applied:
            return
        counters = self.reporter.counters
        counters['grace_waits'] += 1
        if self._lock.wait_for(lambda: self._commands_taken != self._commands_applied, grace):
            counters['grace_answered'] += 1

    def _count_command(self) -> None:
        """Count a commanded step, and whether its command is new since the step before."""
        counters = self.reporter.counters
        counters['commanded_steps'] += 1
        if self._commands_taken != self._commands_applied:
            self._commands_applied = self._commands_taken
            counters['fresh_command_steps'] += 1

    def _raise_priority(self, priority: int) -> None:
        """SCHED_FIFO for this (the stepping) thread; the GIL is then handed over promptly."""
        refused = raise_thread_priority(priority, self.cfg.rate_hz)
        if refused:
            self.get_logger().warning(f'realtime_priority {priority}: not granted ({refused}); '
                                      'stepping with normal scheduling.')
            return
        self.realtime_priority_granted = True
        self.get_logger().info(f'stepping thread at SCHED_FIFO priority {priority}.')

    def _publish_realtime_status(self) -> None:
        # The periods are swapped out under the lock and their percentile taken outside it:
        # the stepping thread waits for this lock at its next tick (it took 0.4 ms in there,
        # a late step now and then in realtime).
        with self._lock.for_callback():
            if not self._gate.is_open or self.io.finished:
                return
            periods, self._periods = self._periods, deque(maxlen=20000)
        jitter = 0.0
        if periods:
            dev = np.abs(np.fromiter(periods, float, len(periods)) - 1.0 / self.cfg.rate_hz)
            jitter = float(np.percentile(dev, 99))
        with self._lock.for_callback():
            if self.io.finished:
                return
            now = time.monotonic()
            steps = self.core.step_index
            elapsed = max(now - self._wall_at_status, 1e-9)
            rate = max(0, steps - self._steps_at_status) / elapsed
            self._steps_at_status, self._wall_at_status = steps, now
            r = self.reporter
            r.step, r.stamp_ns = steps, self.io.stamp_ns
            self._publish([(TOPIC_PLANT_STATUS, self.io.status(rate, jitter))])

    def destroy_node(self) -> None:
        """Stop the stepping thread before the node goes away."""
        self.stop_node()
        self.cleanup_node()
        super().destroy_node()


def load_hops() -> None:
    """Compile (or load) the lockstep hops of the default plant: ``tools/bootstrap.sh``."""
    from stewart_ros.params import resolve_parameters
    from stewart_sim.plant.hop_loop import PlantHops

    values = resolve_parameters(PARAMETERS, {'end_time_s': 1.0}, node='plant')
    PlantHops(make_plant_io(plant_config(values), lambda *_args: None)).load()


def main(args: list[str] | None = None) -> int:
    """Run the plant node (``ros2 run stewart_sim plant``)."""
    return run_node(PlantNode, 'plant', args, parameters=(*PARAMETERS, AUTOSTART),
                    preload=_preload)


def _preload() -> None:
    """``run_node``'s preload: the compiled code the plant loads when it is configured."""
    load_compiled()
    load_hops()


if __name__ == '__main__':
    sys.exit(main())

