"""A run of node processes that a fault test can break: kill, restart, relay, observe.

:class:`FaultRun` starts the nodes of a scenario from its :class:`RunSpec` (the parameters the
orchestrator would give them) as separate processes on the test's ROS domain, each restartable,
with extra ``--ros-args`` per node (a remap for a relay). :class:`Observer` is an in-process
node on a private context that keeps what the tests check: statuses, reports, the LegState
stamps and lengths, the currents.
"""
from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from stewart_interfaces.msg import (ActuatorCurrents, ControllerStatus, LegState, LockstepReport,
                                    PlantStatus, TrajectoryStatus)
from stewart_ros import topics as T
from stewart_sim.engines.dds import param_args
from stewart_sim.engines.procs import NodeProcess, start_node
from stewart_sim.engines.scenario import NODES, RunSpec

#: The fault tests' helper scripts (relay, load driver) run as processes.
SCRIPTS = Path(__file__).resolve().parents[1] / 'faults'


@dataclass
class Seen:
    """What the observer received, with the wall time of reception (monotonic s)."""

    plant: list[tuple[float, Any]] = field(default_factory=list)
    controller: list[tuple[float, Any]] = field(default_factory=list)
    trajectory: list[tuple[float, Any]] = field(default_factory=list)
    reports: list[tuple[float, Any]] = field(default_factory=list)
    legs: list[tuple[float, int, np.ndarray]] = field(default_factory=list)
    currents: list[tuple[float, Any]] = field(default_factory=list)


class Observer:
    """Subscribes to the statuses, reports, LegState and the commands (own context, thread)."""

    def __init__(self, legs: bool = True, currents: bool = False) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('fault_observer', context=self.context)
        self.seen = Seen()
        self._lock = threading.Lock()
        status = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        reports = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

        def keep(into: list) -> Callable[[Any], None]:
            def cb(msg: Any) -> None:
                with self._lock:
                    into.append((time.monotonic(), msg))
            return cb

        self.node.create_subscription(PlantStatus, T.TOPIC_PLANT_STATUS, keep(self.seen.plant),
                                      status)
        self.node.create_subscription(ControllerStatus, T.TOPIC_CONTROLLER_STATUS,
                                      keep(self.seen.controller), status)
        self.node.create_subscription(TrajectoryStatus, T.TOPIC_TRAJECTORY_STATUS,
                                      keep(self.seen.trajectory), status)
        self.node.create_subscription(LockstepReport, T.TOPIC_LOCKSTEP_REPORT,
                                      keep(self.seen.reports), reports)
        if legs:
            from stewart_ros import wire

            def on_legs(data: bytes) -> None:
                m = wire.decode_leg_state(data)
                with self._lock:
                    self.seen.legs.append((time.monotonic(), m.stamp_ns, m.length_m.copy()))
            self.node.create_subscription(LegState, T.TOPIC_LEG_STATE, on_legs,
                                          T.QOS_STREAM, raw=True)
        if currents:
            self.node.create_subscription(ActuatorCurrents, T.TOPIC_CURRENTS,
                                          keep(self.seen.currents), T.QOS_STREAM)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - the context is shutting down
                return

    def wait(self, condition: Callable[[Seen], bool], timeout_s: float = 120.0) -> bool:
        """Wait (bounded, against hangs) until ``condition(seen)`` holds."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if condition(self.seen):
                    return True
            time.sleep(0.05)
        with self._lock:
            return condition(self.seen)

    def snapshot(self) -> Seen:
        with self._lock:
            return Seen(list(self.seen.plant), list(self.seen.controller),
                        list(self.seen.trajectory), list(self.seen.reports),
                        list(self.seen.legs), list(self.seen.currents))

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class FaultRun:
    """The nodes of ``spec`` as restartable processes (see the module docstring)."""

    def __init__(self, spec: RunSpec, out: Path, env: dict[str, str],
                 extra_args: dict[str, list[str]] | None = None,
                 record: bool = True) -> None:
        self.spec, self.out, self.env = spec, out, env
        self.extra = extra_args or {}
        self.sections = {n: dict(v) for n, v in spec.sections.items()}
        self.sections['recorder']['output'] = str(out / 'bag')
        (out / 'logs').mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, NodeProcess] = {}
        self.starts: dict[str, int] = {}
        self.record = record

    def start(self, name: str) -> NodeProcess:
        package, exe = (('stewart_sim', 'recorder') if name == 'recorder' else
                        next((p, e) for p, e, n in NODES if n == name))
        self.starts[name] = self.starts.get(name, 0) + 1
        args = param_args(self.sections[name])
        extra = self.extra.get(name, [])
        if extra:
            args = (args or ['--ros-args']) + extra
        log = self.out / 'logs' / f'{name}{self.starts[name]}.log'
        proc = start_node(package, exe, args, env=self.env, log_path=log, name=name)
        self.procs[name] = proc
        return proc

    def start_all(self) -> None:
        if self.record:
            self.start('recorder')
        for _, _, name in NODES:
            self.start(name)

    def kill(self, name: str) -> None:
        import signal

        proc = self.procs[name]
        proc.popen.send_signal(signal.SIGKILL)
        proc.popen.wait(30)

    def log(self, name: str) -> str:
        n = self.starts.get(name, 0)
        return '\n'.join((self.out / 'logs' / f'{name}{k}.log').read_text(errors='replace')
                         for k in range(1, n + 1))

    def stop(self) -> dict[str, int]:
        """Stop the producers, then the recorder (it closes the bag); exit codes."""
        codes = {}
        for name in ('plant', 'controller', 'trajectory'):
            if name in self.procs:
                codes[name] = self.procs[name].stop()
        if 'recorder' in self.procs:
            codes['recorder'] = self.procs['recorder'].stop(timeout_s=30.0)
        return codes


def start_script(script: str, args: list[str], env: dict[str, str], log: Path) -> Any:
    """Start one of this directory's helper scripts (relay) as a process."""
    import subprocess

    out = open(log, 'wb')  # noqa: SIM115 - owned by the child
    try:
        return subprocess.Popen([sys.executable, str(SCRIPTS / script), *args], env=env,
                                stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL)
    finally:
        out.close()
