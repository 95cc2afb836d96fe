"""``/diagnostics`` of the suite's nodes: what a maintainer reads in rqt_robot_monitor.

Each node publishes a ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` once a second
(wall clock), as ``diagnostic_updater`` does: one ``DiagnosticStatus`` for its loop (running,
at its start gate waiting for whom, stalled waiting for whom, finished, failed; steps per wall
second; its event counters: deadline misses, watchdog trips, conflicts ...) and one for what the
node does (plant: mode, end stops, safe state, achieved rate and jitter; controller:
saturation, stale feedback, invalid demands; trajectory: profile progress or refusal).

The topic is absolute (:data:`~stewart_ros.names.TOPIC_DIAGNOSTICS`): the aggregator and
rqt_robot_monitor read ``/diagnostics`` whatever namespace the node is in, so the namespace is
carried by each status's ``name`` (the node's fully qualified name, ``/platform_a/plant: loop``)
and ``hardware_id`` (``stewart:/platform_a``).

Why the wall clock also in lockstep: a diagnostic is about the process (is it stepping, whom
does it wait for), and a stalled lockstep, whose simulated time stands still, is exactly when it
is needed. The topic is not in the suite's recorded set, so no bag depends on it and lockstep
bags stay independent of the wall clock.

The pure part (:func:`loop_status`, :func:`plant_statuses`, :func:`controller_statuses`,
:func:`trajectory_statuses`) turns a node's facts and its latest status message into
:class:`Diagnostic` values, without rclpy; :class:`DiagnosticsPublisher` is the thin node side.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

__all__ = ['OK', 'WARN', 'ERROR', 'STALE', 'LEVEL_NAMES', 'Diagnostic', 'LoopFacts',
           'loop_status', 'plant_statuses', 'controller_statuses', 'trajectory_statuses',
           'hardware_id', 'to_message', 'DiagnosticsPublisher', 'DIAGNOSTICS_PERIOD_S']

# diagnostic_msgs/DiagnosticStatus levels (bytes in the message).
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}
#: Period of /diagnostics (wall clock, s): the 1 Hz of diagnostic_updater.
DIAGNOSTICS_PERIOD_S = 1.0

# LockstepReport states (stewart_interfaces/msg/LockstepReport; plain ints: no import here).
_RUNNING, _WAITING, _FINISHED, _FAILED = 0, 1, 2, 3
_STATE_NAMES = {_RUNNING: 'running', _WAITING: 'waiting', _FINISHED: 'finished',
                _FAILED: 'failed'}
# PlantStatus modes and TrajectoryStatus states (their .msg constants).
_PLANT_SAFE_STATE, _PLANT_END_STOP = 2, 3
_TRAJ_REFUSED = 3


@dataclass(frozen=True)
class Diagnostic:
    """One ``DiagnosticStatus``: level, name, message, hardware id, key/value pairs."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class LoopFacts:
    """What a node's :class:`~stewart_ros.lockstep.LockstepReporter` knows, at one instant.

    Attributes
    ----------
    node : str
        Fully qualified node name (``/platform_a/plant``).
    state : int
        LockstepReport state (running, waiting, finished, failed).
    step : int
        Step the node is at.
    waiting_for, peer : str
        The input waited for next and its node ('' when none).
    at_gate : bool
        Waiting at its start gate (``waiting_for`` names the missing peers).
    waited_s : float
        Wall time the current wait has lasted (s).
    stall_warning_s : float
        A wait (not at the gate) this long is a stall (s).
    steps_per_wall_s : float
        Steps over the last diagnostics period per wall second.
    counters : dict
        The node's named event counts (deadline_misses, watchdog_trips, conflicts ...).
    message : str
        The reporter's last message (why it failed).
    timing_mode : str
        ``lockstep`` or ``realtime``.
    """

    node: str
    state: int
    step: int
    waiting_for: str = ''
    peer: str = ''
    at_gate: bool = False
    waited_s: float = 0.0
    stall_warning_s: float = 2.0
    steps_per_wall_s: float = 0.0
    counters: Mapping[str, int] = field(default_factory=dict)
    message: str = ''
    timing_mode: str = 'lockstep'


def hardware_id(namespace: str) -> str:
    """Return the ``hardware_id`` of the platform simulated in ``namespace``."""
    return f'stewart:{namespace}'


def _namespace_of(node: str) -> str:
    return node.rsplit('/', 1)[0] or '/'


#: Counters whose growth is a warning (a healthy run keeps them at zero).
_BAD_COUNTERS = ('deadline_misses', 'watchdog_trips', 'rejected_commands', 'late_commands',
                 'conflicts')


def loop_status(f: LoopFacts) -> Diagnostic:
    """Return the status of a node's loop: who it waits for, stalls, counters, rate."""
    values = {'timing_mode': f.timing_mode, 'state': _STATE_NAMES.get(f.state, str(f.state)),
              'step': str(f.step), 'steps_per_wall_s': f'{f.steps_per_wall_s:.1f}',
              'waiting_for': f.waiting_for, 'peer': f.peer, 'waited_s': f'{f.waited_s:.1f}'}
    values.update({k: str(int(v)) for k, v in f.counters.items()})
    bad = {k: int(v) for k, v in f.counters.items() if k in _BAD_COUNTERS and v}
    if f.state == _FAILED:
        level, text = ERROR, f'failed: {f.message}'
    elif f.at_gate:
        level, text = WARN, f.waiting_for or 'start gate: waiting for peers'
    elif f.waiting_for and f.waited_s >= f.stall_warning_s:
        # Lockstep's simulated time stands still in such a wait; a realtime node's goes on.
        level, text = WARN, (f'stalled {f.waited_s:.1f} s: waiting for {f.waiting_for}'
                             if f.timing_mode == 'lockstep' else
                             f'waiting {f.waited_s:.1f} s for {f.waiting_for}')
    elif f.state == _FINISHED:
        level, text = OK, f'finished at step {f.step}'
    else:
        level, text = OK, f'{f.timing_mode}, step {f.step}, {f.steps_per_wall_s:.0f} steps/s'
    if bad and level == OK:
        level = WARN
        text += '; ' + ', '.join(f'{k} {v}' for k, v in sorted(bad.items()))
    return Diagnostic(level, f'{f.node}: loop', text, hardware_id(_namespace_of(f.node)), values)


def plant_statuses(f: LoopFacts, status: Any | None) -> list[Diagnostic]:
    """Return the plant's statuses from its facts and latest ``PlantStatus`` (or None)."""
    out = [loop_status(f)]
    if status is None:
        return out
    legs = [str(i + 1) for i, on in enumerate(status.on_end_stop) if on]
    values = {'mode': status.mode_name, 'sim_time_s': f'{status.sim_time_s:.6f}',
              'achieved_rate_hz': f'{status.achieved_rate_hz:.1f}',
              'jitter_p99_s': f'{status.jitter_p99_s:.6f}',
              'rejected_commands': str(status.rejected_commands),
              'watchdog_trips': str(status.watchdog_trips),
              'deadline_misses': str(int(f.counters.get('deadline_misses', 0))),
              'legs_on_end_stop': ','.join(legs), 'message': status.message}
    if status.mode == _PLANT_SAFE_STATE:
        level, text = ERROR, f'safe state: {status.message or "watchdog or rejected input"}'
    elif status.mode == _PLANT_END_STOP:
        level, text = WARN, f'legs {",".join(legs)} on their end stop'
    elif status.watchdog_trips or status.rejected_commands:
        level, text = WARN, (f'{status.mode_name}; watchdog trips {status.watchdog_trips}, '
                             f'rejected commands {status.rejected_commands}')
    else:
        level, text = OK, status.mode_name
    if f.timing_mode == 'realtime':
        text += f', {status.achieved_rate_hz:.0f} Hz achieved'
    out.append(Diagnostic(level, f'{f.node}: plant', text, out[0].hardware_id, values))
    return out


def controller_statuses(f: LoopFacts, status: Any | None) -> list[Diagnostic]:
    """Return the controller's statuses from its facts and latest ``ControllerStatus``."""
    out = [loop_status(f)]
    if status is None:
        return out
    saturated = [str(i + 1) for i, s in enumerate(status.saturated) if s]
    values = {'feedforward_model': status.feedforward_model,
              'coupling_compensation': str(bool(status.coupling_compensation)).lower(),
              'legs_fresh': str(bool(status.legs_fresh)).lower(),
              'demand_valid': str(bool(status.demand_valid)).lower(),
              'saturated_legs': ','.join(saturated),
              'saturation_events': str(status.saturation_events),
              'rejected_demands': str(status.rejected_demands), 'message': status.message}
    if not status.legs_fresh:
        level, text = ERROR, 'feedback stale: LegState older than the timeout, commands held'
    elif saturated:
        level, text = WARN, f'legs {",".join(saturated)} at the current limit'
    elif not status.demand_valid or status.rejected_demands:
        level, text = WARN, f'{status.rejected_demands} invalid demands replaced'
    else:
        level, text = OK, (f'feedforward {status.feedforward_model}, '
                           f'{status.saturation_events} saturated steps so far')
    out.append(Diagnostic(level, f'{f.node}: controller', text, out[0].hardware_id, values))
    return out


def trajectory_statuses(f: LoopFacts, status: Any | None) -> list[Diagnostic]:
    """Return the trajectory's statuses from its facts and latest ``TrajectoryStatus``."""
    out = [loop_status(f)]
    if status is None:
        return out
    names = ('waiting', 'running', 'done', 'refused')
    state = names[status.state] if status.state < len(names) else str(status.state)
    values = {'profile': status.profile, 'state': state,
              'elapsed_s': f'{status.elapsed_s:.3f}', 'duration_s': f'{status.duration_s:.3f}',
              'message': status.message}
    if status.state == _TRAJ_REFUSED:
        level, text = ERROR, f'profile {status.profile} refused: {status.message}'
    else:
        level, text = OK, (f'profile {status.profile} {state}, {status.elapsed_s:.2f} / '
                           f'{status.duration_s:.2f} s')
    out.append(Diagnostic(level, f'{f.node}: trajectory', text, out[0].hardware_id, values))
    return out


def to_message(diagnostics: Sequence[Diagnostic], stamp: Any) -> Any:
    """Return the ``DiagnosticArray`` of ``diagnostics`` stamped ``stamp``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    msg = DiagnosticArray()
    msg.header.stamp = stamp
    for d in diagnostics:
        s = DiagnosticStatus(level=bytes([d.level]), name=d.name, message=d.message,
                             hardware_id=d.hardware_id)
        s.values = [KeyValue(key=k, value=v) for k, v in d.values.items()]
        msg.status.append(s)
    return msg


#: A node's statuses from its loop facts and its latest status message (None before one).
StatusFunction = Callable[[LoopFacts, Any], list]


class DiagnosticsPublisher:
    """Publish a node's :class:`Diagnostic` list on ``/diagnostics`` at 1 Hz (wall clock).

    Parameters
    ----------
    node : Node
        The publishing node.
    reporter : LockstepReporter
        Its loop facts (state, step, waits, counters) and the last status it counted.
    status_topic : str
        The node's status topic (suite name); its latest message is reported.
    status_type : type
        The node's status message class (``PlantStatus`` ...).
    statuses : callable
        One of the pure functions above.
    timing_mode : str
        ``lockstep`` or ``realtime`` (said in the loop status).
    """

    def __init__(self, node: Any, reporter: Any, status_topic: str, status_type: type,
                 statuses: StatusFunction, timing_mode: str) -> None:
        from rclpy.clock import Clock, ClockType
        from rclpy.qos import QoSProfile

        from diagnostic_msgs.msg import DiagnosticArray

        from .names import TOPIC_DIAGNOSTICS, endpoint_name

        self._node, self._reporter = node, reporter
        reporter.status_topic = status_topic
        self._status_type, self._statuses = status_type, statuses
        self._timing_mode = timing_mode
        self._pub = node.create_publisher(DiagnosticArray, endpoint_name(TOPIC_DIAGNOSTICS),
                                          QoSProfile(depth=10))
        self._last = (time.monotonic(), int(reporter.step))
        self._wall = Clock(clock_type=ClockType.SYSTEM_TIME)
        self.timer = node.create_timer(DIAGNOSTICS_PERIOD_S, self.publish,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def facts(self) -> LoopFacts:
        """Return the node's loop facts now (and restart the rate window)."""
        r = self._reporter
        now, step = time.monotonic(), int(r.step)
        then, before = self._last
        self._last = (now, step)
        return LoopFacts(
            node=self._node.get_fully_qualified_name(), state=int(r.state), step=step,
            waiting_for=r.waiting_for, peer=r.peer, at_gate=bool(r.at_gate),
            waited_s=r.waited_s() if r.waiting_for else 0.0, stall_warning_s=r.stall_warning_s,
            steps_per_wall_s=(step - before) / (now - then) if now > then else 0.0,
            counters=dict(r.counters), message=r.message, timing_mode=self._timing_mode)

    def status(self) -> Any | None:
        """Return the node's latest status message (None before the first)."""
        from rclpy.serialization import deserialize_message

        data = self._reporter.last_status
        return None if data is None else deserialize_message(data, self._status_type)

    def publish(self) -> None:
        """Publish the node's statuses now."""
        msg = to_message(self._statuses(self.facts(), self.status()), self._wall.now().to_msg())
        try:
            self._pub.publish(msg)
        except Exception:  # noqa: BLE001 - the timer firing while SIGINT tears the context down
            if self._node.context.ok():
                raise
