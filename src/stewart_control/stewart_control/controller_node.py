"""Controller node: the paper's section 4 on DDS, a thin adapter.

:class:`stewart_control.controller.Controller` computes (feedforward + PID + coupling
compensation), :class:`stewart_control.controller_io.ControllerIO` turns each step into
messages (the same bytes the in-process engine writes), this node decides when and publishes.
Subscribes to the demand (PlatformMotion) and the measured legs (LegState); publishes the leg
currents (ActuatorCurrents), the forward-kinematics pose estimate (PoseEstimate) and the
demanded legs as a JointState at ``monitor_rate_hz``, and a ControllerStatus. The service
``set_feedforward_model`` switches the inverse-dynamics model at run time.

Timing (``timing_mode``, read-only):

``lockstep`` (default)
    Exactly one command per plant step: once it holds the LegState stamped ``t_k`` *and* the
    demand stamped ``t_k`` (the trajectory publishes ahead, so normally the demand is already
    there) it computes the command and publishes it with ``step = k = round(t_k / dt)``,
    ``dt = 1 / control_rate_hz`` (= the plant's step). A late demand is waited for, without
    timeout and without fallback, and reported on ``/lockstep/report`` after
    ``stall_warning_s``. Status: every ``status_period_s`` of simulated time and on events.
``realtime``
    Once its start gate is open (``wait_for_subscribers``, and publishers of LegState and the
    demand), a command on every LegState with the latest demand (zero-order hold). While
    LegState is missing for more than ``legstate_timeout_s`` (wall clock) the node keeps
    commanding at ``control_rate_hz`` without feedback (``stale_action``), stamped with the
    estimated plant time; a LegState stream that resumes is not a reset, a LegState stamp
    earlier than the previous one is (the plant was reset or restarted: integrators, held
    demand and estimate are reset, no wind-up). When no demand arrived for
    ``demand_timeout_s`` (the trajectory stopped) the controller holds the last demand at rest
    (``stale_demand_action: hold``) or returns smoothly to the neutral pose in
    ``neutral_return_s`` (``neutral``), and reports it; a fresh demand resumes the stream. With
    ``end_time_s`` the LegState stamped at that time gets the last command.

Both modes: a second publisher of ``/legs/currents``, ``/legs/state`` or ``/platform/demand``
is a conflict, logged and reported (``/lockstep/report`` FAILED).
"""
from __future__ import annotations

import stewart_ros.startup  # noqa: F401 - first: a stop while importing is a clean exit

import dataclasses
import math
import sys
from collections import deque
from functools import partial
from typing import TYPE_CHECKING, Any, Deque, List, Optional, Tuple

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter

# The configuration only: the core (stewart_control.controller, whose compiled step numba
# loads when it is imported) is imported where a core is built (make_controller_io), so that
# checking a run's parameters (resolve_controller, the orchestrator before it starts anything)
# does not load numba and the compiled step: seconds of a run's start-up on a loaded machine.
from stewart_control.config import (COMPENSATION_DOFS, FEEDFORWARD_MODELS, STALE_ACTIONS,
                                    ControllerConfig)
from stewart_interfaces.msg import (ControllerStatus, LegState, LockstepReport, MessageBlock,
                                    PlantStatus, PlatformMotion)
from stewart_interfaces.srv import SetFeedforwardModel
from stewart_model import build_platform, default_params_path, load_params
from stewart_model.errors import ParameterError, StewartError
from stewart_model.geometry import Platform
from stewart_ros.diagnostics import DiagnosticsPublisher, controller_statuses
from stewart_ros.lifecycle import AUTOSTART, ManagedNode, declare_or_read
from stewart_ros.blocks import DEMAND_BLOCKS_PARAM, FEED_TOPICS_PARAM, decode_block, feed_topics
from stewart_ros.cpus import CPU_AFFINITY_PARAM, pin_process
from stewart_ros.lockstep import (REPORT_PERIOD_S, ConflictWatch, LockstepReporter, StartGate,
                                  conflict_grace_s, note_published, parse_subscriber_counts,
                                  publish_outputs, start_feed)
from stewart_ros.node import log_to, run_node
from stewart_ros import wire
from stewart_ros.wire import WireError
from stewart_ros.params import (Param, resolve_parameters, validate_changes,
                                validate_value)
from stewart_ros.realtime import make_process_realtime
from stewart_ros.steplock import StepLock
from stewart_ros.topics import (QOS_BLOCKS, QOS_STATUS, QOS_STREAM_REALTIME_READER,
                                SERVICE_SET_FEEDFORWARD_MODEL, SUITE_TOPICS,
                                TOPIC_CONTROLLER_STATUS, TOPIC_CURRENTS, TOPIC_DEMAND,
                                TOPIC_DEMAND_BLOCKS,
                                TOPIC_DEMAND_JOINT_STATES, TOPIC_LEG_STATE, TOPIC_PLANT_STATUS,
                                TOPIC_POSE_ESTIMATE, endpoint_name, message_class)

if TYPE_CHECKING:
    from stewart_control.controller_io import ControllerIO
    from stewart_control.hop_loop import ControllerHops
    from stewart_ros.hops import HopThread

__all__ = ['ControllerNode', 'NodeSettings', 'TIMING_MODES', 'NODE_PARAMETERS',
           'CONFIG_PARAMETERS', 'config_parameters', 'make_controller_io', 'node_settings',
           'resolve_controller', 'parameter_table', 'load_hops', 'main']

TIMING_MODES: Tuple[str, ...] = ('lockstep', 'realtime')
PUBLISHED_TOPICS = (TOPIC_CURRENTS, TOPIC_POSE_ESTIMATE, TOPIC_DEMAND_JOINT_STATES,
                    TOPIC_CONTROLLER_STATUS)
#: Realtime: how often the wall-clock supervisor looks at the streams' ages [s]. (It ran at the
#: control rate, a callback every 1 ms on a loop short of CPU; only the commanding without
#: LegState needs that rate, and its own timer runs only while the stream is stale.)
_SUPERVISOR_PERIOD_S = 0.01
STALE_DEMAND = ('hold', 'neutral')

#: Node-level parameters (the controller's own settings are :func:`config_parameters`).
NODE_PARAMETERS = (
    Param('params_file', '', '', 'platform parameter YAML the controller believes in (nominal '
          'or calibrated); empty = the installed default'),
    Param('timing_mode', 'lockstep', '', 'lockstep: one command per plant step; realtime: on '
          'every LegState with the latest demand', choices=TIMING_MODES),
    Param('control_rate_hz', 0.0, 'Hz', 'control rate, must equal the plant rate_hz; lockstep '
          'step = round(t / dt); 0 = the platform file control.rate_hz', 0.0, 1.0e5),
    Param('monitor_rate_hz', 100.0, 'Hz', 'rate of PoseEstimate and the demanded-legs '
          'JointState in simulated time; 0 = every step (ActuatorCurrents is every step)',
          0.0, 1.0e5),
    Param('status_period_s', 0.1, 's', 'lockstep: ControllerStatus period in simulated time '
          '(plus one on each event)', 1.0e-3, 3600.0),
    Param('status_rate_hz', 10.0, 'Hz', 'realtime: ControllerStatus rate on the wall clock',
          0.1, 1000.0),
    Param('end_time_s', 0.0, 's', 'the run ends after the step at this simulated time (the '
          'controller then reports it has finished); 0 = no end', 0.0, 1.0e7),
    Param('wait_for_subscribers', ['/legs/currents=plant'], '1', "start gate: "
          "'/topic=node+node' (or '/topic=N' subscribers) entries; no command is published "
          'before those nodes subscribe each topic (another subscriber never opens it)',
          kind='str[]'),
    Param('stall_warning_s', 2.0, 's', 'lockstep: report a wait for a peer longer than this '
          '(wall clock; reporting only)', 0.01, 3600.0),
    Param('demand_timeout_s', 0.25, 's', 'realtime: the demand stream counts as stopped when '
          'no demand arrived for this long (wall clock)', 0.001, 60.0),
    Param('stale_demand_action', 'hold', '', 'realtime, demand stream stopped: hold = the last '
          'demand at rest; neutral = a smooth return to the neutral pose', choices=STALE_DEMAND),
    Param('neutral_return_s', 2.0, 's', 'realtime: duration of the return to neutral', 0.01,
          600.0),
    Param('demand_carry_s', 0.005, 's', 'realtime: carry the newest demand (usually a step '
          'old) to the LegState\'s time by its velocity and acceleration, by this much at '
          'most; 0 = use it as it is', 0.0, 1.0),
    Param('realtime_priority', 0, '1', 'realtime: SCHED_FIFO priority (1-99) of every thread '
          'of the node (DDS receive, executor, publish) with its memory locked, as '
          'ros2_control does for its loop (stewart_ros.realtime); 0 = normal scheduling; '
          'refused -> one warning', 0, 99),
    FEED_TOPICS_PARAM,
    DEMAND_BLOCKS_PARAM,
    CPU_AFFINITY_PARAM,
    Param('compiled_hops', True, '', 'lockstep: take, step and answer the plain steps (no '
          'event, no output but the currents) in compiled code, in a thread of the node '
          '(stewart_ros.hops); false = every step through the Python path. The messages are '
          'the same either way'),
)


def config_parameters(defaults: ControllerConfig) -> Tuple[Param, ...]:
    """Return the run-time settable controller parameters, defaults from ``defaults``.

    The gains' defaults come from the platform file's ``control`` group.
    """
    d = defaults
    big = 1.0e6

    def p(name: str, unit: str, text: str, low: float | None = None,
          high: float | None = None, choices: Tuple[str, ...] = ()) -> Param:
        return Param(name, getattr(d, name), unit, text, low, high, choices, read_only=False)

    return (
        p('feedforward_model', '', 'inverse-dynamics model of the feedforward current (none = '
          'zero feedforward)', choices=FEEDFORWARD_MODELS),
        p('kp_a_per_m', 'A/m', 'k_p, proportional gain on the leg length error (eq 33)', 0.0,
          big),
        p('ki_a_per_m_s', 'A/(m s)', 'k_i, integral gain on the leg length error', 0.0, big),
        p('kd_a_s_per_m', 'A s/m', 'k_D, gain on the leg velocity error', 0.0, big),
        p('integral_limit_a', 'A', 'bound on the PID integral current |I|', 1.0e-6, big),
        p('coupling_compensation', '', 'task-space coupling compensation (FK pose error in the '
          'undemanded DOFs -> leg length correction)'),
        p('compensation_dofs', '', 'DOFs the compensation acts on', choices=COMPENSATION_DOFS),
        p('demanded_threshold_m', 'm', 'a translation counts as demanded once the demand moves '
          'it this far (or this fast, per second)', 1.0e-9, 1.0),
        p('demanded_threshold_rad', 'rad', 'a rotation counts as demanded once the demand moves '
          'it this far (or this fast, per second)', 1.0e-9, 1.0),
        p('k_task_p', '1', 'task-space proportional gain of the compensation (also on the twist '
          'error)', 0.0, 1.0e3),
        p('k_task_i_per_s', '1/s', 'task-space integral gain of the compensation', 0.0, 1.0e4),
        p('task_correction_limit_m', 'm', 'bound on each translational pose correction',
          1.0e-9, 1.0),
        p('task_correction_limit_rad', 'rad', 'bound on each rotational pose correction',
          1.0e-9, 1.0),
        p('legstate_timeout_s', 's', 'LegState older than this stops the feedback', 1.0e-6,
          60.0),
        p('stale_action', '', 'command while LegState is stale (feedforward only, or zero)',
          choices=STALE_ACTIONS),
        p('demand_stroke_margin_m', 'm', 'reject demands whose legs come closer than this to a '
          'stroke end', 0.0, 1.0),
        p('demand_condition_limit', '1', 'reject demands whose leg-Jacobian condition number '
          'exceeds this', 1.0 + 1e-9, 1.0e12),
        p('estimate_condition_limit', '1', 'a pose estimate whose leg-Jacobian condition number '
          'exceeds this counts as singular (the last estimate is held)', 1.0 + 1e-9, 1.0e12),
    )


#: ROS parameters that map one-to-one onto :class:`ControllerConfig` fields (run-time
#: settable): the rows of :func:`config_parameters`.
CONFIG_PARAMETERS: Tuple[str, ...] = tuple(p.name for p in config_parameters(ControllerConfig()))


@dataclasses.dataclass(frozen=True)
class NodeSettings:
    """Node-level settings, read once (units in :data:`NODE_PARAMETERS`)."""

    params_file: str
    timing_mode: str
    control_rate_hz: float
    monitor_rate_hz: float
    status_period_s: float
    status_rate_hz: float
    end_time_s: float
    wait_for_subscribers: Tuple[str, ...]
    stall_warning_s: float
    demand_timeout_s: float
    stale_demand_action: str
    neutral_return_s: float
    demand_carry_s: float = 0.005
    realtime_priority: int = 0
    record_feed_topics: Tuple[str, ...] = ()
    demand_blocks: bool = False
    cpu_affinity: Tuple[int, ...] = ()
    compiled_hops: bool = True


def node_settings(values: dict[str, Any], platform: Platform) -> NodeSettings:
    """Build the settings from validated values; ``control_rate_hz`` 0 -> the file's rate."""
    v = {k: values[k] for k in (f.name for f in dataclasses.fields(NodeSettings))}
    v['params_file'] = v['params_file'] or str(default_params_path())
    v['control_rate_hz'] = v['control_rate_hz'] or float(platform.params.control.rate_hz)
    v['wait_for_subscribers'] = tuple(v['wait_for_subscribers'])
    parse_subscriber_counts(v['wait_for_subscribers'])
    v['record_feed_topics'] = feed_topics(v['record_feed_topics'], PUBLISHED_TOPICS)
    v['cpu_affinity'] = tuple(v['cpu_affinity'] or ())
    return NodeSettings(**v)


def _every(rate_hz: float, step_rate_hz: float) -> int:
    return 1 if rate_hz <= 0.0 else max(1, int(round(step_rate_hz / rate_hz)))


def make_controller_io(settings: NodeSettings, platform: Platform, config: ControllerConfig,
                       log: Any) -> ControllerIO:
    """Build the core and its messages (the one place both engines do it)."""
    from stewart_control.controller import Controller
    from stewart_control.controller_io import ControllerIO, ControllerIOConfig

    rate = settings.control_rate_hz
    io_cfg = ControllerIOConfig(
        dt_ns=int(round(1e9 / rate)), monitor_every=_every(settings.monitor_rate_hz, rate),
        status_every=max(1, int(round(settings.status_period_s * rate))),
        end_step=int(round(settings.end_time_s * rate)),
        neutral_return_s=settings.neutral_return_s, demand_carry_s=settings.demand_carry_s)
    return ControllerIO(Controller(platform, config), io_cfg, log)


def resolve_controller(given: dict[str, Any]) -> Tuple[NodeSettings, ControllerConfig, Platform]:
    """Return what a controller node started with the parameters ``given`` would run.

    Without rclpy: the in-process engine, and the orchestrator's check before starting
    anything.

    Raises
    ------
    ParameterError
        Unknown parameter name or invalid value, named.
    """
    node_names = {p.name for p in NODE_PARAMETERS}
    node_given = {k: v for k, v in given.items() if k in node_names}
    rest = {k: v for k, v in given.items() if k not in node_names}
    values = resolve_parameters(NODE_PARAMETERS, node_given, node='controller')
    platform = load_platform(values['params_file'])
    settings = node_settings(values, platform)
    defaults = ControllerConfig.from_params(platform.params)
    config_values = resolve_parameters(config_parameters(defaults), rest, node='controller')
    return settings, defaults.replace(**config_values), platform


def parameter_table() -> Tuple[Param, ...]:
    """Return every parameter of the node, with the default platform's defaults (``--help``)."""
    return NODE_PARAMETERS + config_parameters(
        ControllerConfig.from_params(load_platform('').params))


def load_platform(values_or_path: Any) -> Platform:
    """Build the controller's platform from its ``params_file`` (empty: the default)."""
    return build_platform(load_params(values_or_path or default_params_path()))


class ControllerNode(ManagedNode):
    """ROS 2 managed node around :class:`ControllerIO` (module docstring).

    Life cycle (:mod:`stewart_ros.lifecycle`): configure reads and checks the parameters and
    the platform file, builds the controller and its compiled step and the publishers;
    activate opens the start gate and commands. ``autostart`` (default true) does both in the
    constructor.

    Raises
    ------
    ParameterError
        At construction, for an invalid parameter (named with its value) or platform file.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller', **kwargs)
        self.start()

    @property
    def resumable(self) -> bool:  # type: ignore[override]
        """A realtime controller continues after deactivate + activate; lockstep cannot."""
        return self.settings.timing_mode == 'realtime'

    def configure_node(self) -> None:
        """Read and check the parameters and the platform file; build the controller."""
        values = declare_or_read(self, NODE_PARAMETERS)
        self.platform = load_platform(values['params_file'])
        self.settings = node_settings(values, self.platform)
        defaults = ControllerConfig.from_params(self.platform.params)
        self._config_table = config_parameters(defaults)
        config = defaults.replace(**declare_or_read(self, self._config_table))
        self.io = make_controller_io(self.settings, self.platform, config, self._log)
        self.core = self.io.core
        self._dt_ns = self.io.config.dt_ns
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._pubs = {t: self.create_publisher(message_class(SUITE_TOPICS[t].msgtype),
                                               endpoint_name(t), SUITE_TOPICS[t].qos)
                      for t in PUBLISHED_TOPICS}
        self.reporter = LockstepReporter(self, 'controller', PUBLISHED_TOPICS,
                                         self.settings.stall_warning_s,
                                         realtime=self.settings.timing_mode == 'realtime')
        self.diagnostics = DiagnosticsPublisher(self, self.reporter, TOPIC_CONTROLLER_STATUS,
                                                ControllerStatus, controller_statuses,
                                                self.settings.timing_mode)
        # Callbacks that touch the adapter take it: in lockstep the hop thread steps it.
        self._lock = StepLock()
        self._hops: ControllerHops | None = None
        self._hop_thread: HopThread | None = None
        if self.settings.compiled_hops and self.settings.timing_mode == 'lockstep':
            from stewart_control.hop_loop import ControllerHops    # numba, rcl: lockstep only

            self._hops = ControllerHops(self.io)
            self._hops.load()
            # The LegState reader now, not at activation: the plant's gate waits for it.
            self._hops.attach(self, self._pubs[TOPIC_CURRENTS], self._lock)
        self.feed = start_feed(self, self.settings.record_feed_topics if
                               self.settings.timing_mode == 'lockstep' else (), self.reporter,
                               self._dt_ns, self._pubs,
                               lock=self._lock if self._hops is not None else None)
        self.create_service(SetFeedforwardModel, endpoint_name(SERVICE_SET_FEEDFORWARD_MODEL),
                            self._on_set_model)
        self.conflicts = ConflictWatch(self, {TOPIC_CURRENTS: 1, TOPIC_LEG_STATE: 1,
                                              TOPIC_DEMAND: 1},
                                       grace_s=conflict_grace_s(self.settings.timing_mode))
        self.create_timer(REPORT_PERIOD_S, self._check_conflicts, clock=self._steady)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        c = self.core.config
        self.get_logger().info(
            f'controller ready: {self.settings.timing_mode}, {self.settings.control_rate_hz:g} '
            f'Hz, feedforward {c.feedforward_model}, gains kp={c.kp_a_per_m:g} A/m '
            f'ki={c.ki_a_per_m_s:g} A/(m s) kd={c.kd_a_s_per_m:g} A s/m, coupling compensation '
            f'{"on" if c.coupling_compensation else "off"}, params {self.settings.params_file}')
        self._publish([(TOPIC_CONTROLLER_STATUS, self.io.status())])

    def activate_node(self) -> None:
        """Open the start gate and command (lockstep or realtime)."""
        # Here, not at configure: the compiled code loads there on any CPU, beside the
        # plant's (stewart_ros.cpus).
        pin_process(self.settings.cpu_affinity, self._log, 'controller')
        if self.settings.timing_mode == 'lockstep':
            self._setup_lockstep()
        else:
            self._setup_realtime()

    # ------------------------------------------------------------------ shared
    def _log(self, level: str, text: str) -> None:
        log_to(self.get_logger(), level, text)

    def _publish(self, outputs: List[Tuple[str, bytes]]) -> None:
        publish_outputs(self.context, self._pubs, outputs, self.reporter)

    def _check_conflicts(self) -> None:
        if self.reporter.state == LockstepReport.STATE_FAILED:
            return
        text = self.conflicts.check()
        if text:
            self.reporter.counters['conflicts'] = 1
            with self._lock.for_callback():
                self._publish([(TOPIC_CONTROLLER_STATUS, self.io.event(text, 'error'))])
            self.reporter.fail(f'controller: {text}')

    def _validate_parameters(self, parameters: List[Parameter]) -> SetParametersResult:
        result = validate_changes(self._config_table, parameters)
        if not result.successful:
            return result
        changes = {p.name: p.value for p in parameters if p.name in CONFIG_PARAMETERS}
        try:
            if changes:
                self.core.config.replace(**changes)
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: List[Parameter]) -> None:
        by_name = {p.name: p for p in self._config_table}
        changes = {p.name: validate_value(by_name[p.name], p.value) for p in parameters
                   if p.name in CONFIG_PARAMETERS}
        if changes:
            with self._lock.for_callback():     # the hop run refreshes its law after this
                self.core.reconfigure(**changes)
                self._publish([(TOPIC_CONTROLLER_STATUS,
                                self.io.event(f'parameters changed: {changes}', 'info'))])

    def _on_set_model(self, request: SetFeedforwardModel.Request,
                      response: SetFeedforwardModel.Response) -> SetFeedforwardModel.Response:
        result = self.set_parameters([Parameter('feedforward_model', value=request.model)])[0]
        response.success = bool(result.successful)
        response.message = (f'feedforward model is now {request.model!r}' if result.successful
                            else result.reason)
        return response

    # ------------------------------------------------------------------ lockstep
    def _setup_lockstep(self) -> None:
        blocks = self.settings.demand_blocks
        demand_topic = TOPIC_DEMAND_BLOCKS if blocks else TOPIC_DEMAND
        self._gate = StartGate(self, parse_subscriber_counts(self.settings.wait_for_subscribers),
                               inputs={TOPIC_LEG_STATE: 'plant', demand_topic: 'trajectory'},
                               reporter=self.reporter)
        if self.feed is not None:
            self.feed.hold_until(self._gate)
        self._held: List[Tuple[str, bytes]] = []   # inputs that arrived before the gate opened
        #: Hops: demands from the executor thread for the hop thread, with their decoding.
        self._queued_demands: Deque[Tuple[bytes, Optional[wire.Motion]]] = deque()
        self._demand_wait = False                  # the hop thread waits for a demand
        qos = SUITE_TOPICS[TOPIC_LEG_STATE].qos
        if blocks:
            self.create_subscription(MessageBlock, endpoint_name(TOPIC_DEMAND_BLOCKS),
                                     self._on_demand_block, QOS_BLOCKS, raw=True)
        else:
            self.create_subscription(PlatformMotion, endpoint_name(TOPIC_DEMAND),
                                     self._on_demand, qos, raw=True)
        if self._hops is None:
            # partial, not a lambda: its remaining parameter is typed (raw=True hands bytes).
            self.create_subscription(LegState, endpoint_name(TOPIC_LEG_STATE),
                                     partial(self._on_lockstep_input, 'legs'), qos, raw=True)
        else:
            from stewart_ros.hops import HopThread

            self._hop_thread = HopThread('controller hops', self._lock, self._hop_round,
                                         self._hops_failed)
        self._gate_timer = self.create_timer(0.05, self._on_gate, clock=self._steady)
        if self._hop_thread is not None:
            self._hop_thread.start()

    def stop_node(self) -> None:
        """Stop the hop thread (deactivate, shutdown, destroy)."""
        thread = getattr(self, '_hop_thread', None)
        if thread is not None and thread.stop():
            self._hop_thread = None            # else kept: its port may still be in use

    def cleanup_node(self) -> None:
        """Release the hops' port and companion node (made by configure)."""
        hops = getattr(self, '_hops', None)
        if hops is not None and getattr(self, '_hop_thread', None) is None:
            hops.close()

    def destroy_node(self) -> None:
        """Stop the hop thread before the node goes away."""
        self.stop_node()
        self.cleanup_node()
        super().destroy_node()

    def _on_gate(self) -> None:
        with self._lock.for_callback():
            if self._gate.check(self._pubs):
                self._gate_timer.cancel()
                held, self._held = self._held, []
                for kind, data in held:
                    self._on_lockstep_input(kind, data)
                self._update_report()

    def _on_demand(self, data: bytes) -> None:
        if self._hops is not None:
            self._queue_demands([data])
            return
        self._on_lockstep_input('demand', data)

    def _queue_demands(self, demands: List[bytes]) -> None:
        """Hand demands to the hop thread, decoded here (executor thread, off the step's path).

        The thread takes them before its next run, without stopping one for them: a demand
        arrives ~50 steps before its step. Only a thread waiting for a demand is woken.
        """
        z0 = self.io.neutral_height_m
        try:
            decoded: List[Optional[wire.Motion]] = list(wire.decode_motions(demands, z0))
        except WireError:
            decoded = []
            for data in demands:
                try:
                    decoded.append(wire.decode_motion(data, z0))
                except WireError:
                    decoded.append(None)         # the adapter decodes it again and reports it
        self._queued_demands.extend(zip(demands, decoded))
        if self._demand_wait and self._hops is not None:
            self._hops.wake()

    def _take_demands(self) -> None:
        """Hop thread: take the queued demands into the adapter and the hop's store, in order."""
        queue = self._queued_demands
        while queue:
            data, decoded = queue.popleft()
            self._on_lockstep_input('demand', data, decoded)

    def _on_lockstep_input(self, kind: str, data: bytes,
                           decoded: Optional[wire.Motion] = None) -> None:
        """Take a demand or a LegState through the adapter (the Python path); publish."""
        if not self._gate.is_open:
            self._held.append((kind, data))
            return
        if kind == 'demand':
            out = (self._hops.on_demand(data, decoded) if self._hops is not None
                   else self.io.on_lockstep_demand(data, decoded))
        else:
            out = self.io.on_lockstep_legs(data)
            if self._hops is not None:
                self._hops.note_step()
        if out:
            self._publish(out)
            self._update_report()
        elif kind == 'legs':
            self._update_report()

    def _on_demand_block(self, data: bytes) -> None:
        """Take the trajectory's demands of one tick, each as a demand on its own topic."""
        try:
            block = decode_block(data)
        except WireError as err:
            with self._lock.for_callback():
                self._publish([(TOPIC_CONTROLLER_STATUS, self.io.event(
                    f'malformed {TOPIC_DEMAND_BLOCKS} block ignored: {err}', 'error'))])
            return
        demands = [message for topic, message in block.messages if topic == TOPIC_DEMAND]
        if self._hops is not None:
            self._queue_demands(demands)
            return
        for message in demands:
            self._on_lockstep_input('demand', message)

    # ------------------------------------------------------------------ lockstep: hops
    def _hop_round(self) -> None:
        """One round of the hop thread, under the lock: a compiled run, or one LegState.

        Compiled only while the adapter would do nothing but step (``ControllerIO.hop_ready``)
        and the start gate is open; every other LegState goes to :meth:`_on_lockstep_input`
        as the executor would hand it over (stewart_control.hop_loop).
        """
        from stewart_control import hop_loop

        hops, io = self._hops, self.io
        assert hops is not None and hops.port is not None
        self._take_demands()
        if not (self._gate.is_open and io.hop_ready):
            # Set before the queue is looked at again: a demand queued after that wakes the
            # wait (_queue_demands), one queued before it is taken here.
            self._demand_wait = io.waiting_for_demand_ns is not None
            self._take_demands()
            length = hops.port.take()
            self._demand_wait = False
            if length != 0:
                self._on_hop_message(length)
            return
        k = io.last_step + 1
        run = hops.run(io.next_output_step(k) - k + 1)
        for data in hops.published(run.done - (run.why == hop_loop.RUN_UNSENT)):
            note_published(self.reporter, TOPIC_CURRENTS, data)
        self.reporter.counters['compiled_steps'] = hops.steps
        hop_loop.count_run(self.reporter.counters, run.why)
        if run.done:
            rest = hops.after(k + run.done - 1)
            if run.why == hop_loop.RUN_UNSENT and self.context.ok():
                raise StewartError(f'publishing {TOPIC_CURRENTS} failed (rcl return code '
                                   f'{run.length})')
            self._publish(rest)
            self._update_report()
        if run.why in (hop_loop.RUN_HANDBACK, hop_loop.RUN_ERROR):
            self._on_hop_message(run.length)

    def _on_hop_message(self, length: int) -> None:
        """Hand a LegState the hops did not take to the Python path (or fail on rcl's error)."""
        assert self._hops is not None and self._hops.port is not None
        data = self._hops.port.handed_over(length, self.context.ok())
        if data is not None:
            self._take_demands()                 # the demands queued before this LegState
            self._on_lockstep_input('legs', data)

    def _hops_failed(self, text: str) -> None:
        """Fail the run: the hop thread ended on an error (a lost step is a lost run)."""
        self.get_logger().error(f'lockstep stopped: {text}')
        self.reporter.fail(f'controller: {text}')

    def _update_report(self) -> None:
        r = self.reporter
        waiting = self.io.waiting_for_demand_ns
        if waiting is not None:
            r.step, r.stamp_ns = int(round(waiting / self._dt_ns)), waiting
            r.waiting_for, r.peer = (f'{TOPIC_DEMAND} stamped {waiting * 1e-9:.6f} s '
                                     '(trajectory)'), 'trajectory'
        elif self.io.finished:
            if r.state != LockstepReport.STATE_FINISHED:
                r.step = self.io.last_step
                r.waiting_for, r.peer = '', ''
                r.finish(f'command of the end step {self.io.last_step} sent')
        else:
            nxt = self.io.last_step + 1
            r.step, r.stamp_ns = nxt, nxt * self._dt_ns
            r.waiting_for, r.peer = f'{TOPIC_LEG_STATE} step {nxt} (plant)', 'plant'

    # ------------------------------------------------------------------ realtime
    def _setup_realtime(self) -> None:
        self._gate = StartGate(self, parse_subscriber_counts(self.settings.wait_for_subscribers),
                               inputs={TOPIC_LEG_STATE: 'plant', TOPIC_DEMAND: 'trajectory'},
                               reporter=self.reporter)
        self._step_counter = 0
        self._last_legs_wall = -math.inf
        self._last_demand_wall = -math.inf
        self._wall_stale = False
        self._early_legs: Optional[bytes] = None
        self.create_subscription(PlatformMotion, endpoint_name(TOPIC_DEMAND),
                                 self._on_realtime_demand,
                                 QOS_STREAM_REALTIME_READER, raw=True)
        self.create_subscription(LegState, endpoint_name(TOPIC_LEG_STATE),
                                 self._on_realtime_legs,
                                 QOS_STREAM_REALTIME_READER, raw=True)
        # The plant's FINISHED status (reliable, latched) ends the run even when the LegState
        # of the end time was lost (a best-effort realtime stream): no commands without
        # feedback after the plant stopped.
        self.create_subscription(PlantStatus, endpoint_name(TOPIC_PLANT_STATUS),
                                 self._on_plant_status,
                                 QOS_STATUS)
        self.create_timer(1.0 / self.settings.status_rate_hz, self._realtime_status,
                          clock=self._steady)
        self.create_timer(_SUPERVISOR_PERIOD_S, self._supervise, clock=self._steady)
        self._stale_timer = self.create_timer(1.0 / self.settings.control_rate_hz,
                                              self._command_stale, clock=self._steady)
        self._stale_timer.cancel()        # runs only while no LegState comes (_supervise)
        self._gate_timer = self.create_timer(0.05, self._on_realtime_gate, clock=self._steady)
        make_process_realtime(self.settings.realtime_priority, self._log, 'controller',
                              self.settings.control_rate_hz)

    def _on_realtime_gate(self) -> None:
        if self._gate.check(self._pubs):
            self._gate_timer.cancel()
            # Open on the graph, but nothing to answer until the plant's LegState comes: say so
            # (logged after stall_warning_s) rather than wait silently.
            self.reporter.waiting_for = f'{TOPIC_LEG_STATE}: the first LegState (plant)'
            self.reporter.peer = 'plant'
            early, self._early_legs = self._early_legs, None
            if early is not None:
                # The plant's step 0 came before this gate opened: command it now (the plant
                # starts its clock with the first command).
                self._on_realtime_legs(early)

    def _on_plant_status(self, msg: PlantStatus) -> None:
        if msg.mode != PlantStatus.MODE_FINISHED or not self._gate.is_open \
                or self.reporter.state == LockstepReport.STATE_FINISHED:
            return
        self.io.realtime_finished = True
        r = self.reporter
        r.step, r.stamp_ns = self.io.last_step, self.io.last[0] if self.io.last else 0
        r.finish(f'the plant finished ({msg.message})')

    def _realtime_status(self) -> None:
        if self._gate.is_open and not self.io.realtime_finished:
            r = self.reporter
            r.step = self.io.last_step
            self._publish([(TOPIC_CONTROLLER_STATUS, self.io.status())])

    def _now_wall(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _on_realtime_demand(self, data: bytes) -> None:
        self.io.on_realtime_demand(data)
        self._last_demand_wall = self._now_wall()
        if self.io.demand_source != 'stream':
            status = self.io.set_demand_source('stream')
            if status is not None:
                self._publish([(TOPIC_CONTROLLER_STATUS, status)])

    def _on_realtime_legs(self, data: bytes) -> None:
        if not self._gate.is_open:
            self._early_legs = data          # the newest one, for when the gate opens
            return
        if self.io.realtime_finished:
            return
        if not math.isfinite(self._last_legs_wall):
            self.reporter.waiting_for = self.reporter.peer = ''   # the first LegState came
        self._last_legs_wall = self._now_wall()
        if self._wall_stale:
            self._wall_stale = False
            self._stale_timer.cancel()
            self._publish([(TOPIC_CONTROLLER_STATUS, self.io.event('LegState arriving again',
                                                                   'info'))])
        out, _ = self.io.on_realtime_legs(data, self._step_counter)
        if out:
            self._step_counter = self.io.last_step + 1
            self._publish(out)
        if self.io.realtime_finished and self.reporter.state != LockstepReport.STATE_FINISHED:
            r = self.reporter
            r.step, r.stamp_ns = self.io.last_step, self.io.last[0] if self.io.last else 0
            r.finish(f'command of the end time sent (step {self.io.last_step})')

    def _supervise(self) -> None:
        if not self._gate.is_open or self.io.realtime_finished:
            return
        now = self._now_wall()
        # The demand stream: hold the last demand at rest (or return to neutral) once it stops.
        if (math.isfinite(self._last_demand_wall) and self.io.demand_source == 'stream'
                and now - self._last_demand_wall > self.settings.demand_timeout_s):
            status = self.io.set_demand_source(self.settings.stale_demand_action)
            if status is not None:
                self._publish([(TOPIC_CONTROLLER_STATUS, status)])
        timeout_s = self.core.config.legstate_timeout_s
        stale = math.isfinite(self._last_legs_wall) and now - self._last_legs_wall > timeout_s
        if stale and not self._wall_stale:
            self._wall_stale = True
            self._publish([(TOPIC_CONTROLLER_STATUS, self.io.event(
                f'no LegState for more than {timeout_s:g} s (wall)'))])
            self._command_stale()
            self._stale_timer.reset()

    def _command_stale(self) -> None:
        """Keep commanding (feedforward or zero) on the demand; the core sees the age grow."""
        if not self._wall_stale or self.io.realtime_finished:
            self._stale_timer.cancel()
            return
        age_ns = int(min(self._now_wall() - self._last_legs_wall, 1e6) * 1e9)
        out = self.io.on_realtime_stale(age_ns, self._step_counter)
        if out:
            self._publish(out)
            self._step_counter += 1



def load_hops() -> None:
    """Compile (or load) the lockstep hops of the default controller: tools/bootstrap.sh."""
    from stewart_control.hop_loop import ControllerHops

    settings, config, platform = resolve_controller({})
    ControllerHops(make_controller_io(settings, platform, config, lambda *_args: None)).load()


def main(args: Optional[List[str]] = None) -> int:
    """Run the controller node (``ros2 run stewart_control controller``)."""
    return run_node(ControllerNode, 'controller', args,
                    parameters=lambda: (*parameter_table(), AUTOSTART), preload=_load_compiled)


def _load_compiled() -> None:
    """``run_node``'s preload: the compiled code the controller loads when it is configured."""
    from stewart_control.controller import load_compiled

    load_compiled()
    load_hops()


if __name__ == '__main__':
    sys.exit(main())
