"""The DDS engine: plant, controller, trajectory and recorder as separate node processes, as
users run them (resolved the way ``ros2 run`` does, DDS on loopback, a domain of the run's own).

Lockstep: every node gets the run's end time, its start gate and (plant, recorder) the
recorder window from the :class:`~stewart_sim.scenario.RunSpec`. This process only watches:
it reads the nodes' ``/lockstep/report`` (wall-clock facts), shows progress, names a late node
when the lockstep stalls (after ``stall_warning_s``) and ends the run with an error when a
stall exceeds ``stall_abort_s`` — it never lets the run continue with different data. The run
is complete when plant, controller and trajectory have finished (their last step is the end
step) and the recorder has received every message they published on the recorded topics; then
the producers are stopped (the plant first) and the recorder last, which closes the bag.

Realtime: the plant steps on the wall clock; the run ends when the trajectory reports DONE.

Domain: ``--domain-id``, else a ``ROS_DOMAIN_ID`` the user exported (not the default that
``tools/env.sh`` sets), else a free one from ``domain_coordinator``.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from stewart_sim.procs import NodeProcess, allocate_domain_id, ros_environment, start_node
from stewart_sim.scenario import (DEFAULT_STALL_ABORT_S, DEFAULT_TIMEOUT_S, NODES, RunError,
                                  RunSpec)

__all__ = ['DdsResult', 'NodeLaunch', 'node_launches', 'run_dds', 'param_args', 'choose_domain',
           'write_run_yaml']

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


def node_launches(spec: RunSpec, bag: Path | str) -> list[NodeLaunch]:
    """The node processes of ``spec``, recorder first (the order they are started in).

    The one list the DDS engine starts and ``launch/sim.launch.py`` describes, so a launch by
    ``ros2 launch`` and ``stewart-sim run`` cannot drift apart.
    """
    rec = {**spec.sections['recorder'], 'output': str(bag)}
    return [NodeLaunch('stewart_sim', 'recorder', 'recorder', rec)] + [
        NodeLaunch(package, exe, name, dict(spec.sections[name])) for package, exe, name in NODES]


def choose_domain(domain_id: int | None) -> tuple[int, object]:
    """The run's ROS_DOMAIN_ID and a holder to keep while it runs (module docstring rule)."""
    if domain_id is not None:
        return int(domain_id), None
    user = os.environ.get('ROS_DOMAIN_ID')
    if user and user != os.environ.get('STEWART_ENV_DOMAIN_ID'):
        return int(user), None
    return allocate_domain_id()


class _Monitor:
    """A small node in this process that reads the reports and statuses of the run."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from stewart_interfaces.msg import LockstepReport, PlantStatus, TrajectoryStatus
        from stewart_ros.topics import (QOS_STATUS, TOPIC_LOCKSTEP_REPORT, TOPIC_PLANT_STATUS,
                                        TOPIC_TRAJECTORY_STATUS)

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node('stewart_sim_orchestrator', context=self.context)
        self.reports: dict[str, Any] = {}
        self.plant: Any = None
        self.traj: Any = None
        latest = QoSProfile(depth=1, reliability=QOS_STATUS.reliability,
                            durability=QOS_STATUS.durability)
        reports = QoSProfile(depth=16, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.seen: dict[str, float] = {}     # node -> wall time of its newest report
        self.node.create_subscription(LockstepReport, TOPIC_LOCKSTEP_REPORT, self._on_report,
                                      reports)
        self.node.create_subscription(PlantStatus, TOPIC_PLANT_STATUS,
                                      lambda m: setattr(self, 'plant', m), latest)
        self.node.create_subscription(TrajectoryStatus, TOPIC_TRAJECTORY_STATUS,
                                      lambda m: setattr(self, 'traj', m), latest)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_report(self, msg: Any) -> None:
        self.reports[msg.node] = msg
        self.seen[msg.node] = time.monotonic()

    def spin(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


#: A node whose report is older than this (wall, s) is not responding: it is itself the late
#: one whatever its last report said (a frozen process keeps its last, transient-local report).
REPORT_STALE_S = 4 * 0.5


def _late_node(reports: dict[str, Any], seen: dict[str, float] | None = None,
               now: float | None = None) -> tuple[str, str, float] | None:
    """(late node, what is waited for, seconds) of a stalled lockstep, or None.

    Follows the chain of waits from the longest waiter: a node waited for that itself waits
    is followed; one that does not wait, or has stopped reporting, is the late node.
    """
    from stewart_interfaces.msg import LockstepReport

    def responsive(name: str) -> bool:
        return seen is None or now is None or now - seen.get(name, now) <= REPORT_STALE_S

    # A wait at the start gate (peer '') is start-up, bounded by the run's timeout, not a stall.
    waiting = {n: r for n, r in reports.items()
               if r.state == LockstepReport.STATE_WAITING and responsive(n) and r.peer}
    if not waiting:
        return None
    start = max(waiting.values(), key=lambda r: r.waited_s)
    visited = {start.node}
    current = start
    while current.peer in waiting and current.peer not in visited:
        visited.add(current.peer)
        current = waiting[current.peer]
    late = current.peer or current.node
    return late, f'{current.node} waits for {current.waiting_for}', start.waited_s


def run_dds(spec: RunSpec, out: Path, say: Say, *, timeout_s: float = DEFAULT_TIMEOUT_S,
            stall_abort_s: float = DEFAULT_STALL_ABORT_S,
            domain_id: int | None = None) -> DdsResult:
    """Run ``spec`` as node processes; the bag goes to ``out / 'bag'``, logs to ``out/logs``."""
    bag = out / 'bag'
    (out / 'logs').mkdir(parents=True, exist_ok=True)
    domain, hold = choose_domain(domain_id)
    env = ros_environment(domain_id=domain)
    # This process's monitor node must be on the same (loopback) domain.
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env['ROS_AUTOMATIC_DISCOVERY_RANGE']
    say(f"scenario '{spec.scenario}' ({spec.description}), {spec.timing_mode}, engine dds, "
        f'ROS_DOMAIN_ID={domain}, output {out}')
    procs: list[NodeProcess] = []
    wall0 = time.monotonic()
    monitor = _Monitor()
    result = DdsResult(0.0, 0.0, 0, domain)
    try:
        for node in node_launches(spec, bag):
            procs.append(start_node(node.package, node.executable, param_args(node.parameters),
                                    env=env, log_path=out / 'logs' / f'{node.name}.log',
                                    name=node.name))
        if spec.timing_mode == 'lockstep':
            _watch_lockstep(spec, procs, monitor, say, result, timeout_s, stall_abort_s)
        else:
            _watch_realtime(procs, monitor, say, result, timeout_s)
    finally:
        # The producers first, the plant (clock owner) before the others; the recorder last,
        # so it closes the bag with every message it was sent.
        for proc in procs[1:]:
            proc.stop()
        recorder_code = procs[0].stop(timeout_s=30.0) if procs else None
        monitor.close()
        del hold
    if not (bag / 'metadata.yaml').is_file():
        raise RunError(f'the recorder did not close {bag} (exit code {recorder_code}); see '
                       f"{out / 'logs' / 'recorder.log'}")
    result.wall_time_s = time.monotonic() - wall0
    return result


def _check_alive(procs: list[NodeProcess]) -> None:
    for proc in procs:
        code = proc.poll()
        if code is not None:
            raise RunError(f"node '{proc.name}' exited with code {code} during the run; last "
                           f'log lines ({proc.log_path}):\n{proc.log_tail()}')


def _watch_lockstep(spec: RunSpec, procs: list[NodeProcess], monitor: _Monitor, say: Say,
                    result: DdsResult, timeout_s: float, stall_abort_s: float) -> None:
    from stewart_interfaces.msg import LockstepReport

    deadline = time.monotonic() + timeout_s
    last_print = last_stall_print = 0.0
    last_step = 0
    last_late = ''
    first_step_wall: tuple[float, int] | None = None
    producers = ('plant', 'controller', 'trajectory')
    dt = 1.0 / spec.step_rate_hz
    end_step = int(round(spec.end_time_s * spec.step_rate_hz))
    stall_since: dict[str, float] = {}
    while True:
        monitor.spin(0.05)
        _check_alive(procs)
        reports = monitor.reports
        traj = monitor.traj
        if traj is not None and traj.state == traj.STATE_REFUSED:
            raise RunError(f'trajectory refused the profile: {traj.message}')
        for name, rep in reports.items():
            if rep.state == LockstepReport.STATE_FAILED:
                raise RunError(f'{name} stopped the run: {rep.message}')
        now = time.monotonic()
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
        if done and _recorded_everything(spec, reports):
            if first_step_wall is not None:
                wall, step = first_step_wall
                result.stepping_wall_s = (now - wall) * end_step / max(end_step - step, 1)
            result.steps = end_step
            result.sim_time_s = end_step * dt
            result.counts = {n: dict(zip(r.topics, r.counts)) for n, r in reports.items()}
            return
        if now - last_print > 2.0:
            plant = reports.get('plant')
            if plant is not None:
                rate = (f', {(plant.step - last_step) / (now - last_print):.0f} steps/s'
                        if last_print else '')
                say(f'{spec.scenario}: t = {plant.step * dt:.2f} / {spec.end_time_s:.2f} s '
                    f'({100.0 * plant.step / max(end_step, 1):.0f} %){rate}')
                last_step = plant.step
            else:
                say('waiting for the nodes to connect ...')
            last_print = now
        if now > deadline:
            raise RunError(f'run did not finish within {timeout_s:.0f} s (wall)')


def _recorded_everything(spec: RunSpec, reports: dict[str, Any]) -> bool:
    """True once the recorder has received every message published on the recorded topics."""
    rec = reports.get('recorder')
    if rec is None:
        return False
    received = dict(zip(rec.topics, rec.counts))
    for topic in spec.recorded_topics:
        published = sum(dict(zip(r.topics, r.counts)).get(topic, 0)
                        for n, r in reports.items() if n != 'recorder')
        if received.get(topic, 0) < published:
            return False
    return True


def _watch_realtime(procs: list[NodeProcess], monitor: _Monitor, say: Say, result: DdsResult,
                    timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    last_print = 0.0
    while True:
        monitor.spin(0.05)
        _check_alive(procs)
        traj, plant = monitor.traj, monitor.plant
        if traj is not None and traj.state == traj.STATE_REFUSED:
            raise RunError(f'trajectory refused the profile: {traj.message}')
        if traj is not None and traj.state == traj.STATE_DONE:
            result.sim_time_s = float(plant.sim_time_s) if plant is not None else traj.elapsed_s
            result.steps = int(plant.step) if plant is not None else 0
            return
        now = time.monotonic()
        if now - last_print > 2.0:
            last_print = now
            if traj is not None and traj.duration_s > 0:
                rate = f', plant {plant.achieved_rate_hz:.0f} steps/s' if plant else ''
                say(f'{traj.profile}: t = {traj.elapsed_s:.2f} / {traj.duration_s:.2f} s'
                    f'{rate}')
            else:
                say('waiting for the nodes to connect ...')
        if now > deadline:
            raise RunError(f'run did not finish within {timeout_s:.0f} s (wall)')


def write_run_yaml(spec: RunSpec, out: Path, extra: dict[str, Any]) -> None:
    """run.yaml: what was run (spec) and how it went (wall-clock facts)."""
    (out / 'run.yaml').write_text(yaml.safe_dump({**spec.to_dict(), **extra}, sort_keys=False))
