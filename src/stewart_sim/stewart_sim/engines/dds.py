"""The DDS engine: plant, controller, trajectory and recorder as separate node processes.

The nodes run as users run them (resolved the way ``ros2 run`` does, DDS on loopback, a
domain of the run's own).

Lockstep: every node gets the run's end time, its start gate and (plant, recorder) the
recorder window from the :class:`~stewart_sim.engines.scenario.RunSpec`. This process only watches:
it reads the nodes' ``/lockstep/report`` (wall-clock facts), shows progress, names a late node
when the lockstep stalls (after ``stall_warning_s``) and ends the run with an error when a
stall exceeds ``stall_abort_s`` — it never lets the run continue with different data. The run
is complete when plant, controller and trajectory have finished (their last step is the end
step) and the recorder has received every message they published on the recorded topics; then
the producers are stopped (the plant first) and the recorder last, which closes the bag.

Realtime: the plant steps on the wall clock, from the moment its start gate opens; the
profile starts once the controller's commands reach the plant; the run is complete when plant,
controller and trajectory have reached the end time (FINISHED reports) and the recorder has
received what they published, or stopped receiving: what it did not get is counted as dropped
(the run's verdict bounds it) — a realtime run never waits for the recorder.

Both modes: a second publisher of ``/clock``, ``/legs/state``, ``/legs/currents`` or
``/platform/demand`` on the run's domain (another run, a stray node), or a node reporting
FAILED (it saw conflicting commands), ends the run within seconds with an error naming the
publishers.

Namespace: ``--namespace NS`` starts every node with ``-r __ns:=NS`` and watches the run there;
the nodes' topics, services and lockstep reports move with it (``/NS/legs/state``, ``/NS/clock``),
so two runs share a domain. The bag stores the suite's names (``/legs/state``) all the same, the
namespace in its custom data (``stewart_sim.bags.recorder_node``).

Domain: ``--domain-id``, else a ``ROS_DOMAIN_ID`` the user exported (not the default that
``tools/env.sh`` sets), else a free one from ``domain_coordinator``.
"""
from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from stewart_ros.discovery import with_discovery_profile
from stewart_ros.names import (ROOT_NAMESPACE, TOPIC_CLOCK, TOPIC_CURRENTS, TOPIC_DEMAND,
                               TOPIC_LEG_STATE, endpoint_name, normalize_namespace)
from stewart_sim.engines.procs import (NodeProcess, allocate_domain_id, ros_environment,
                                       start_node, stop_all)
from stewart_sim.engines.scenario import (DEFAULT_STALL_ABORT_S, DEFAULT_TIMEOUT_S, NODES,
                                          RunError, RunSpec)

__all__ = ['DdsResult', 'NodeLaunch', 'node_launches', 'run_dds', 'param_args', 'namespace_args',
           'choose_domain', 'write_run_yaml', 'recorded_everything']

Say = Callable[[str], None]


@dataclass
class DdsResult:
    """What a DDS run did."""

    sim_time_s: float
    wall_time_s: float
    steps: int
    domain_id: int
    stalls: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, dict[str, int]] = field(default_factory=dict)
    stepping_wall_s: float = 0.0    # from the plant's first step to the end (no start-up)
    counters: dict[str, dict[str, int]] = field(default_factory=dict)   # node -> name -> n
    dropped: dict[str, int] = field(default_factory=dict)   # topic -> published - recorded
    timing_mode: str = 'lockstep'
    #: Wall time of the run's phases (s): ``startup`` (nodes started to the first step),
    #: ``stepping``, ``bag_closing`` (the nodes stopped, the recorder's bag closed); and
    #: ``nodes``: per node, when its first report arrived (``up``) and when it left its start
    #: gate (``gate_open``), seconds after the processes were started.
    timings_s: dict[str, Any] = field(default_factory=dict)

    def live_facts(self) -> dict[str, Any]:
        """Return what :func:`~stewart_sim.analysis.verdict.judge` takes from wall-clock facts."""
        facts: dict[str, Any] = {'steps': self.steps, 'dropped': dict(self.dropped)}
        if self.timing_mode == 'realtime':
            plant = self.counters.get('plant', {})
            facts['deadline_misses'] = int(plant.get('deadline_misses', 0))
            if 'fresh_command_steps' in plant:
                facts['fresh_command_steps'] = int(plant['fresh_command_steps'])
        return facts


def param_args(params: dict[str, Any]) -> list[str]:
    """``--ros-args -p name:=value ...`` for a parameter section."""
    args: list[str] = []
    for key, value in params.items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(_scalar(v) for v in value) + ']'
        else:
            text = _scalar(value)
        args += ['-p', f'{key}:={text}']
    return ['--ros-args', *args] if args else []


def namespace_args(namespace: str) -> list[str]:
    """``--ros-args -r __ns:=NS`` that puts a node in ``namespace`` (none for the root)."""
    ns = normalize_namespace(namespace)
    return [] if ns == ROOT_NAMESPACE else ['--ros-args', '-r', f'__ns:={ns}']


def _scalar(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)            # 2.0 stays a double, every digit kept
    if isinstance(value, str) and (value == '' or any(c in value for c in ',[]:')):
        return "'" + value.replace("'", "\\'") + "'"
    return str(value)


@dataclass(frozen=True)
class NodeLaunch:
    """One node process of a run: what ``ros2 run`` / a launch file starts."""

    package: str
    executable: str
    name: str
    parameters: dict[str, Any]


def node_launches(spec: RunSpec, bag: Path | str, managed: bool = False) -> list[NodeLaunch]:
    """Return the node processes of ``spec``, recorder first (the order they start in).

    The one list the DDS engine starts and ``launch/sim.launch.py`` describes, so a launch by
    ``ros2 launch`` and ``stewart-sim run`` cannot drift apart. ``managed``: plant, controller
    and trajectory get ``autostart: false`` and wait for their lifecycle transitions (what the
    DDS engine drives: configure all, then activate all; :mod:`stewart_ros.lifecycle`).
    """
    rec = {**spec.sections['recorder'], 'output': str(bag)}
    lifecycle = {'autostart': False} if managed else {}
    return [NodeLaunch('stewart_sim', 'recorder', 'recorder', rec)] + [
        NodeLaunch(package, exe, name, {**spec.sections[name], **lifecycle})
        for package, exe, name in NODES]


def choose_domain(domain_id: int | None) -> tuple[int, object]:
    """Return the run's ROS_DOMAIN_ID and a holder to keep while it runs (module rule)."""
    if domain_id is not None:
        return int(domain_id), None
    user = os.environ.get('ROS_DOMAIN_ID')
    if user and user != os.environ.get('STEWART_ENV_DOMAIN_ID'):
        return int(user), None
    return allocate_domain_id()


#: Wall time the orchestrator's node may take to close [s] (a clean close takes ~10 ms).
CLOSE_TIMEOUT_S = 10.0
#: Set when a monitor's DDS teardown did not end (:meth:`_Monitor.close`): this process's
#: DDS objects are then left to a hard exit (the CLI's ``os._exit``), not to destructors.
TEARDOWN_HUNG = threading.Event()


class _Monitor:
    """A small node in this process that reads the reports and statuses of the run."""

    def __init__(self, namespace: str = '/', wall0: float | None = None) -> None:
        import rclpy
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from stewart_interfaces.msg import LockstepReport, PlantStatus, TrajectoryStatus
        from stewart_ros.topics import (QOS_STATUS, TOPIC_LOCKSTEP_REPORT, TOPIC_PLANT_STATUS,
                                        TOPIC_TRAJECTORY_STATUS)

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        # In the run's namespace: the relative names below resolve where the nodes publish.
        self.node = Node('stewart_sim_orchestrator', namespace=namespace, context=self.context)
        self.reports: dict[str, Any] = {}
        self.plant: Any = None
        self.traj: Any = None
        latest = QoSProfile(depth=1, reliability=QOS_STATUS.reliability,
                            durability=QOS_STATUS.durability)
        reports = QoSProfile(depth=16, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.seen: dict[str, float] = {}     # node -> wall time of its newest report
        #: When the run's processes were started (wall, monotonic): the origin of
        #: :meth:`milestones`.
        self.wall0 = time.monotonic() if wall0 is None else wall0
        self._up: dict[str, float] = {}        # node -> wall time of its first report
        self._gate_open: dict[str, float] = {}  # node -> first report past its start gate
        self.node.create_subscription(LockstepReport, endpoint_name(TOPIC_LOCKSTEP_REPORT),
                                      self._on_report, reports)
        self.node.create_subscription(PlantStatus, endpoint_name(TOPIC_PLANT_STATUS),
                                      lambda m: setattr(self, 'plant', m), latest)
        self.node.create_subscription(TrajectoryStatus, endpoint_name(TOPIC_TRAJECTORY_STATUS),
                                      lambda m: setattr(self, 'traj', m), latest)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_report(self, msg: Any) -> None:
        from stewart_ros.lockstep import START_GATE

        now = time.monotonic()
        self.reports[msg.node] = msg
        self.seen[msg.node] = now
        self._up.setdefault(msg.node, now)
        if msg.node not in self._gate_open and not str(msg.waiting_for).startswith(START_GATE):
            self._gate_open[msg.node] = now

    def milestones(self) -> dict[str, dict[str, float]]:
        """Per node: its first report (``up``) and past its start gate (``gate_open``).

        Seconds after the processes were started, on this process's clock when the reports
        arrived (a report is published every 0.5 s: the figures are that coarse).
        """
        out: dict[str, dict[str, float]] = {}
        for name, t in self._up.items():
            out[name] = {'up': round(t - self.wall0, 3)}
            if name in self._gate_open:
                out[name]['gate_open'] = round(self._gate_open[name] - self.wall0, 3)
        return out

    def conflict(self, own: int = 1) -> str:
        """Return a publisher beyond ``own`` of a topic only this run publishes ('' when none).

        ``own = 0`` before the run's managed nodes are configured (they have no publisher yet):
        any publisher is then another run's.
        """
        for topic in EXCLUSIVE_TOPICS:
            infos = self.node.get_publishers_info_by_topic(endpoint_name(topic))
            if len(infos) > own:
                names = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos)
                return (f'{len(infos)} publishers of {topic} on ROS_DOMAIN_ID '
                        f'{os.environ.get("ROS_DOMAIN_ID")} (nodes {", ".join(names)}): another '
                        'run or node shares this domain; the run stops rather than mix its '
                        'data (use --domain-id, or unset ROS_DOMAIN_ID for a free one)')
        return ''

    def spin(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def close(self, timeout_s: float = CLOSE_TIMEOUT_S) -> bool:
        """Destroy the node and the context; False if that did not end within ``timeout_s``.

        Fast DDS 2.14 can deadlock deleting a DataWriter while it removes a remote participant
        that just left (``ResourceEvent::unregister_timer``; eProsima/Fast-DDS#6502): seen
        once here, 14 min in this call after a realtime run under two CPU hogs. The teardown
        runs in a daemon thread, so a run that recorded everything still ends; the caller
        then leaves the rest to the process exit (:data:`TEARDOWN_HUNG`).
        """
        import rclpy

        def teardown() -> None:
            self.executor.shutdown()
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)

        thread = threading.Thread(target=teardown, name='monitor-teardown', daemon=True)
        thread.start()
        thread.join(timeout_s)
        if thread.is_alive():
            TEARDOWN_HUNG.set()
            return False
        return True


#: The nodes of a run, as their reports name them (the recorder first: it starts first).
RUN_NODES = ('recorder', *(name for _, _, name in NODES))
#: The nodes the engine drives through their life cycle (the recorder is a plain node).
MANAGED_NODES = tuple(name for _, _, name in NODES)
#: Topics each run has exactly one publisher of (a second one is another run on the domain).
EXCLUSIVE_TOPICS = (TOPIC_CLOCK, TOPIC_LEG_STATE, TOPIC_CURRENTS, TOPIC_DEMAND)
#: Realtime: how long to wait for the recorder after the producers finished (wall, s) while
#: its counts still grow.
REALTIME_DRAIN_S = 5.0
#: Period of the orchestrator's graph check for a second publisher (wall, s).
CONFLICT_CHECK_S = 1.0

#: A node whose report is older than this (wall, s) is not responding: it is itself the late
#: one whatever its last report said (a frozen process keeps its last, transient-local report).
REPORT_STALE_S = 4 * 0.5


def _late_node(reports: dict[str, Any], seen: dict[str, float] | None = None,
               now: float | None = None) -> tuple[str, str, float] | None:
    """(late node, what is waited for, seconds) of a stalled lockstep, or None.

    Follows the chain of waits from the longest stalled waiter: a node waited for that itself
    waits (for however short a time) is followed; one that does not wait, or has stopped
    reporting, is the late node. When the
    chain closes on itself (a frozen node's last report still says it waits, e.g. the
    trajectory for the next /clock tick, until it goes stale), the member of the cycle heard
    from least recently is the late one: the others keep reporting their growing waits.
    """
    from stewart_interfaces.msg import LockstepReport

    def responsive(name: str) -> bool:
        return seen is None or now is None or now - seen.get(name, now) <= REPORT_STALE_S

    # Every responsive node that waits for a peer, also for less than stall_warning_s; a stall
    # is a wait above it (STATE_WAITING). A wait at the start gate (peer '') is start-up,
    # bounded by the run's timeout, not a stall.
    waiting = {n: r for n, r in reports.items()
               if r.state in (LockstepReport.STATE_RUNNING, LockstepReport.STATE_WAITING)
               and responsive(n) and r.peer}
    stalled = [r for r in waiting.values() if r.state == LockstepReport.STATE_WAITING]
    if not stalled:
        return None
    start = max(stalled, key=lambda r: r.waited_s)
    visited = {start.node}
    current = start
    chain = [start.node]
    while current.peer in waiting and current.peer not in visited:
        visited.add(current.peer)
        chain.append(current.peer)
        current = waiting[current.peer]
    late = current.peer or current.node
    if current.peer in visited and seen is not None:
        cycle = chain[chain.index(current.peer):]
        late = min(cycle, key=lambda n: seen.get(n, -math.inf))
        current = next(r for r in waiting.values() if r.peer == late)
    if _starting(reports.get(late), start.step):
        return None
    return late, f'{current.node} waits for {current.waiting_for}', start.waited_s


def _starting(report: Any, step: int) -> bool:
    """Whether a wait for the node of ``report`` is start-up rather than a stall.

    It is when that node is still at its start gate, or (for the first step) has not reported
    yet: its process is still starting; :func:`_startup_text` names it.
    """
    from stewart_ros.lockstep import START_GATE

    if report is None:
        return step == 0
    return str(report.waiting_for).startswith(START_GATE)


def _startup_text(reports: dict[str, Any], names: tuple[str, ...]) -> str:
    """Name the nodes of ``names`` not yet past their start gate and what each waits for.

    '' once every node has reported and none is at its gate.
    """
    from stewart_ros.lockstep import START_GATE

    parts = []
    for name in names:
        rep = reports.get(name)
        if rep is None:
            parts.append(f'{name} not up yet (no report)')
        elif str(rep.waiting_for).startswith(START_GATE):
            parts.append(f'{name} at its {rep.waiting_for}')
    return '; '.join(parts)


def run_dds(spec: RunSpec, out: Path, say: Say, *, timeout_s: float = DEFAULT_TIMEOUT_S,
            stall_abort_s: float = DEFAULT_STALL_ABORT_S,
            domain_id: int | None = None, namespace: str = ROOT_NAMESPACE) -> DdsResult:
    """Run ``spec`` as node processes; the bag goes to ``out / 'bag'``, logs to ``out/logs``.

    ``namespace``: the ROS namespace of every node of the run (module docstring).
    """
    namespace = normalize_namespace(namespace)
    bag = out / 'bag'
    (out / 'logs').mkdir(parents=True, exist_ok=True)
    domain, hold = choose_domain(domain_id)
    env = ros_environment(domain_id=domain)
    # This process's monitor node must be on the same (loopback) domain.
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env['ROS_AUTOMATIC_DISCOVERY_RANGE']
    with_discovery_profile(os.environ)   # the same discovery timing as its nodes
    say(f"scenario '{spec.scenario}' ({spec.description}), {spec.timing_mode}, engine dds, "
        f'ROS_DOMAIN_ID={domain}'
        + (f', namespace {namespace}' if namespace != ROOT_NAMESPACE else '') + f', output {out}')
    procs: list[NodeProcess] = []
    recorded = False            # the recorder has every message published (lockstep's end)
    wall0 = time.monotonic()
    monitor: _Monitor | None = None
    result = DdsResult(0.0, 0.0, 0, domain, timing_mode=spec.timing_mode)
    try:
        # Every node process is started (they import and connect in parallel, the longest part
        # of a start-up) before this process builds its own monitor node: its reports arrive
        # anyway (transient local), and its rclpy start no longer delays theirs.
        for node in node_launches(spec, bag, managed=True):
            args = param_args(node.parameters) + namespace_args(namespace)
            procs.append(start_node(node.package, node.executable, args, env=env,
                                    log_path=out / 'logs' / f'{node.name}.log', name=node.name))
        monitor = _Monitor(namespace, wall0)
        if spec.timing_mode == 'lockstep':
            _watch_lockstep(spec, procs, monitor, say, result, timeout_s, stall_abort_s)
            recorded = True
        else:
            _watch_realtime(spec, procs, monitor, say, result, timeout_s)
    finally:
        stopping = time.monotonic()
        # This process's own node closes first, while the nodes' participants are still there
        # (Fast DDS's teardown can deadlock with the removal of a participant that just left).
        if monitor is not None:
            result.timings_s['nodes'] = monitor.milestones()
            if not monitor.close():
                say(f'the orchestrator node did not close within {CLOSE_TIMEOUT_S:g} s (Fast '
                    'DDS teardown; eProsima/Fast-DDS#6502): the nodes are stopped anyway')
        recorder_code = _stop_nodes(procs, recorded)
        del hold
    if not (bag / 'metadata.yaml').is_file():
        raise RunError(f'the recorder did not close {bag} (exit code {recorder_code}); see '
                       f"{out / 'logs' / 'recorder.log'}")
    end = time.monotonic()
    result.wall_time_s = end - wall0
    result.timings_s.update(_phases(result, wall0, stopping, end))
    return result


def _stop_nodes(procs: list[NodeProcess], recorded: bool) -> int | None:
    """Stop the run's processes (``procs[0]``: the recorder); return the recorder's exit code.

    The producers get SIGINT first, the plant (clock owner) before the others, all at once
    (their shutdowns overlap). The recorder must close its bag with every message it was sent:
    once it has them all (``recorded``: a lockstep run's end, nothing more is published) it
    stops with the producers; otherwise (realtime, a failed run) after they exited.
    """
    if not procs:
        return None
    recorder, producers = procs[0], procs[1:]
    if recorded:
        return stop_all([*producers, recorder], [5.0] * len(producers) + [30.0])[-1]
    stop_all(producers)
    return recorder.stop(timeout_s=30.0)


def _phases(result: DdsResult, wall0: float, stopping: float, end: float) -> dict[str, float]:
    """Start-up, stepping and bag closing of a finished run (wall, s).

    Stepping is the plant's first step to its last (``stepping_wall_s``, lockstep; realtime
    steps for the run's simulated time); start-up is what came before it.
    """
    stepping = result.stepping_wall_s if result.stepping_wall_s > 0 else result.sim_time_s
    stepping = min(stepping, stopping - wall0)
    return {'startup': round(stopping - wall0 - stepping, 3), 'stepping': round(stepping, 3),
            'bag_closing': round(end - stopping, 3)}


def _check_alive(procs: list[NodeProcess]) -> None:
    for proc in procs:
        code = proc.poll()
        if code is not None:
            raise RunError(f"node '{proc.name}' exited with code {code} during the run; last "
                           f'log lines ({proc.log_path}):\n{proc.log_tail()}')


class _Transitions:
    """Drive the managed nodes: configure every one, then activate every one.

    Each request goes out once the node's ``change_state`` service is up (a node takes 8-15 s
    to start here); the monitor's spin completes the answers. A refused transition ends the
    run with the node's log (it says why, e.g. a bad parameter).
    """

    def __init__(self, procs: list[NodeProcess], monitor: _Monitor) -> None:
        from lifecycle_msgs.srv import ChangeState

        from stewart_ros.lifecycle import CHANGE_STATE

        self._procs = {p.name: p for p in procs}
        self._monitor = monitor
        self._clients = {name: monitor.node.create_client(ChangeState, f'{name}/{CHANGE_STATE}')
                         for name in MANAGED_NODES if name in self._procs}
        self._phases = ['configure', 'activate']
        self._pending: dict[str, Any] = {}
        self._done: set[str] = set()

    def __call__(self) -> None:
        if not self._phases:
            return
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        phase = self._phases[0]
        if phase == 'configure' and not self._pending and not self._done:
            # Another run's nodes answer the same lifecycle services (same names, same domain):
            # a transition sent to them would hit a node that is already active. Stop first.
            why = self._monitor.conflict(own=0)
            if why:
                raise RunError(why)
        for name, client in self._clients.items():
            if name not in self._done and name not in self._pending and client.service_is_ready():
                servers = self._monitor.node.count_services(client.srv_name)
                if servers > 1:             # another run's node of the same name answers too
                    raise RunError(f'{servers} servers of {client.srv_name} on ROS_DOMAIN_ID '
                                   f'{os.environ.get("ROS_DOMAIN_ID")}: another run or node '
                                   'shares this domain; the run stops rather than drive its '
                                   'nodes (use --domain-id, or unset ROS_DOMAIN_ID for a free '
                                   'one)')
                request = ChangeState.Request()
                request.transition.id = (Transition.TRANSITION_CONFIGURE if phase == 'configure'
                                         else Transition.TRANSITION_ACTIVATE)
                self._pending[name] = client.call_async(request)
        for name, future in list(self._pending.items()):
            if not future.done():
                continue
            del self._pending[name]
            if not future.result().success:
                proc = self._procs[name]
                raise RunError(f"node '{name}' refused to {phase}; last log lines "
                               f'({proc.log_path}):\n{proc.log_tail()}')
            self._done.add(name)
        if len(self._done) == len(self._clients):
            self._phases.pop(0)
            self._done.clear()


class _Checks:
    """What both watch loops check every turn.

    Lifecycle transitions still due, processes, FAILED reports, a refused profile, and (every
    :data:`CONFLICT_CHECK_S`) a second publisher on the domain.
    """

    def __init__(self, procs: list[NodeProcess], monitor: _Monitor) -> None:
        self.procs, self.monitor = procs, monitor
        self.transitions = _Transitions(procs, monitor)
        self._next_graph = 0.0

    def __call__(self, now: float) -> None:
        from stewart_interfaces.msg import LockstepReport

        self.transitions()
        _check_alive(self.procs)
        traj = self.monitor.traj
        if traj is not None and traj.state == traj.STATE_REFUSED:
            raise RunError(f'trajectory refused the profile: {traj.message}')
        for name, rep in self.monitor.reports.items():
            if rep.state == LockstepReport.STATE_FAILED:
                raise RunError(f'{name} stopped the run: {rep.message}')
        if now >= self._next_graph:
            self._next_graph = now + CONFLICT_CHECK_S
            text = self.monitor.conflict()
            if text:
                raise RunError(text)


def _counters(reports: dict[str, Any]) -> dict[str, dict[str, int]]:
    return {n: dict(zip(r.counters, (int(v) for v in r.counter_values)))
            for n, r in reports.items()}


def _watch_lockstep(spec: RunSpec, procs: list[NodeProcess], monitor: _Monitor, say: Say,
                    result: DdsResult, timeout_s: float, stall_abort_s: float) -> None:
    from stewart_interfaces.msg import LockstepReport

    deadline = time.monotonic() + timeout_s
    last_stall_print = 0.0
    last_late = ''
    progress = _LockstepProgress(spec, say)
    first_step_wall: tuple[float, int] | None = None
    producers = ('plant', 'controller', 'trajectory')
    dt = 1.0 / spec.step_rate_hz
    end_step = int(round(spec.end_time_s * spec.step_rate_hz))
    stall_since: dict[str, float] = {}
    checks = _Checks(procs, monitor)
    while True:
        monitor.spin(0.05)
        now = time.monotonic()
        checks(now)
        reports = monitor.reports
        late = _late_node(reports, monitor.seen, now)
        if late is not None:
            node, what, waited = late
            stall_since.setdefault(node, now)
            if now - last_stall_print > 5.0 or node != last_late:
                last_stall_print, last_late = now, node
                say(f'lockstep stalled {waited:.1f} s (wall): {what}; late node: {node}')
            if waited > stall_abort_s:
                result.stalls.append({'late_node': node, 'what': what, 'waited_s': waited})
                raise RunError(f'lockstep stalled for {waited:.0f} s (> stall_abort_s '
                               f'{stall_abort_s:g} s): {what}; late node: {node}. The run '
                               'stops rather than continue with different data.')
        else:
            for node, since in stall_since.items():
                result.stalls.append({'late_node': node, 'waited_s': round(now - since, 3)})
                say(f'lockstep continues: {node} was late for {now - since:.1f} s (wall); '
                    'nothing computed or recorded changed')
            stall_since.clear()
            last_late = ''
        done = all(n in reports and reports[n].state == LockstepReport.STATE_FINISHED
                   for n in producers)
        plant = reports.get('plant')
        if first_step_wall is None and plant is not None and plant.step > 0:
            first_step_wall = (now, plant.step)
        if done and recorded_everything(spec.recorded_topics, reports):
            if first_step_wall is not None:
                wall, step = first_step_wall
                result.stepping_wall_s = (now - wall) * end_step / max(end_step - step, 1)
            result.steps = end_step
            result.sim_time_s = end_step * dt
            result.counts = {n: dict(zip(r.topics, r.counts)) for n, r in reports.items()}
            result.counters = _counters(reports)
            return
        progress(reports, now)
        if now > deadline:
            raise RunError(f'run did not finish within {timeout_s:.0f} s (wall)'
                           + _startup_suffix(reports))


class _LockstepProgress:
    """Every 2 s (wall): who is still starting, or how far the plant is."""

    def __init__(self, spec: RunSpec, say: Say) -> None:
        self.spec, self.say = spec, say
        self.last_print = 0.0
        self.last_step = 0
        self.said_starting = ('', 0.0)     # the start-up line last printed, and when

    def __call__(self, reports: dict[str, Any], now: float) -> None:
        if now - self.last_print <= 2.0:
            return
        spec, plant = self.spec, reports.get('plant')
        starting = _startup_text(reports, RUN_NODES)
        if starting:
            # When who is missing changes, else every 10 s: a start-up takes 10-30 s.
            if starting != self.said_starting[0] or now - self.said_starting[1] > 10.0:
                self.said_starting = (starting, now)
                self.say(f'waiting for the nodes to connect: {starting}')
        elif plant is not None:
            end_step = int(round(spec.end_time_s * spec.step_rate_hz))
            rate = (f', {(plant.step - self.last_step) / (now - self.last_print):.0f} steps/s'
                    if self.last_print else '')
            self.say(f'{spec.scenario}: t = {plant.step / spec.step_rate_hz:.2f} / '
                     f'{spec.end_time_s:.2f} s ({100.0 * plant.step / max(end_step, 1):.0f} %)'
                     f'{rate}')
            self.last_step = plant.step
        self.last_print = now


def _startup_suffix(reports: dict[str, Any]) -> str:
    text = _startup_text(reports, RUN_NODES)
    return f'; still starting: {text}' if text else ''


def recorded_everything(recorded_topics: tuple[str, ...], reports: dict[str, Any]) -> bool:
    """Return True once the recorder received every message published on recorded topics.

    ``reports``: the newest ``LockstepReport`` of each node, by node name (the launch file's
    ``run_end`` node asks the same question).
    """
    rec = reports.get('recorder')
    if rec is None:
        return False
    received = dict(zip(rec.topics, rec.counts))
    for topic in recorded_topics:
        published = sum(dict(zip(r.topics, r.counts)).get(topic, 0)
                        for n, r in reports.items() if n != 'recorder')
        if received.get(topic, 0) < published:
            return False
    return True


def _dropped(spec: RunSpec, reports: dict[str, Any]) -> dict[str, int]:
    """Per recorded topic: messages published minus messages the recorder received."""
    rec = reports.get('recorder')
    received = dict(zip(rec.topics, rec.counts)) if rec is not None else {}
    out = {}
    for topic in spec.recorded_topics:
        published = sum(dict(zip(r.topics, r.counts)).get(topic, 0)
                        for n, r in reports.items() if n != 'recorder')
        out[topic] = max(0, int(published) - int(received.get(topic, 0)))
    return out


def _watch_realtime(spec: RunSpec, procs: list[NodeProcess], monitor: _Monitor, say: Say,
                    result: DdsResult, timeout_s: float) -> None:
    from stewart_interfaces.msg import LockstepReport

    deadline = time.monotonic() + timeout_s
    last_print = 0.0
    producers = ('plant', 'controller', 'trajectory')
    checks = _Checks(procs, monitor)
    finished_at: float | None = None
    last_received = -1
    last_growth = 0.0
    while True:
        monitor.spin(0.05)
        now = time.monotonic()
        checks(now)
        reports, plant, traj = monitor.reports, monitor.plant, monitor.traj
        done = all(n in reports and reports[n].state == LockstepReport.STATE_FINISHED
                   for n in producers)
        if done:
            if finished_at is None:
                finished_at = last_growth = now
            rec = reports.get('recorder')
            received = sum(rec.counts) if rec is not None else 0
            if received != last_received:
                last_received, last_growth = received, now
            if (recorded_everything(spec.recorded_topics, reports)
                    or now - last_growth > REALTIME_DRAIN_S):
                result.steps = int(reports['plant'].step)
                result.sim_time_s = result.steps / spec.step_rate_hz
                result.counts = {n: dict(zip(r.topics, r.counts)) for n, r in reports.items()}
                result.counters = _counters(reports)
                result.dropped = _dropped(spec, reports)
                return
        elif now - last_print > 2.0:
            last_print = now
            if traj is not None and traj.duration_s > 0 and plant is not None:
                rate = f', plant {plant.achieved_rate_hz:.0f} steps/s'
                say(f'{traj.profile}: t = {plant.sim_time_s:.2f} / {spec.end_time_s:.2f} s '
                    f'(profile {traj.elapsed_s:.2f} / {traj.duration_s:.2f} s){rate}')
            else:
                say('waiting for the nodes to connect: '
                    + (_startup_text(reports, RUN_NODES) or 'the profile has not started'))
        if now > deadline:
            raise RunError(f'run did not finish within {timeout_s:.0f} s (wall)'
                           + _startup_suffix(reports))


def write_run_yaml(spec: RunSpec, out: Path, extra: dict[str, Any]) -> None:
    """run.yaml: what was run (spec) and how it went (wall-clock facts)."""
    (out / 'run.yaml').write_text(yaml.safe_dump({**spec.to_dict(), **extra}, sort_keys=False))
