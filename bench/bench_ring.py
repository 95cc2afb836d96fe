"""DDS round-trip ceiling for lockstep: N rclpy processes pass one message around a ring.

Lockstep runs plant ⇄ controller (and trajectory) as a round of messages between processes per
step, so the rounds per wall second a bare ring reaches are the most any lockstep run can reach
on this machine. The ring does no work besides building, sending and receiving its messages:

* 2 processes (plant ⇄ controller): A publishes ``LegState``, B answers each with
  ``ActuatorCurrents``, A answers that with the next ``LegState``, ...
* 3 processes: ``LegState`` A→B, ``PlatformMotion`` B→C, ``ActuatorCurrents`` C→A.

Every hop uses ``stewart_ros.topics.QOS_STREAM`` (reliable, volatile, keep last), nodes
with the default options (parameter services on, as the suite's nodes) and, by default, a
``SingleThreadedExecutor`` through ``stewart_ros.node.spin`` (``STEWART_EXECUTOR=single``; the
suite's nodes now default to the C++ executor, the ``events_until`` variant). Variants show
where the time goes:

* ``--raw``: publish pre-serialized bytes and subscribe with ``raw=True`` (no message objects, no
  (de)serialization in Python); the object mode builds each message as the suite's nodes do
  (``stewart_ros.convert``) and reads only the stamp of what it receives;
* ``--executor events|events_until|events_once``: ``rclpy.experimental.EventsExecutor`` (C++)
  instead of the Python executor. In rclpy 7.1.5 its ``spin()`` (``events``) dispatches nothing,
  not even timers, busy on ~70 % of a core, and ignores SIGINT/SIGTERM: the ring never closes
  and is reported as stalled. ``events_until`` spins the same executor inside
  ``spin_until_future_complete(never_done, timeout_sec=3600)``, which works (and stops cleanly
  on SIGINT); ``events_once`` calls its ``spin_once(timeout_sec=0.1)`` in a Python loop;
* ``--executor compiled`` (with ``--raw``): no executor and no Python per message; each
  process's hops run in one numba loop calling rcl itself (``ring_compiled``,
  ``stewart_ros.rcl_direct``), what nodes with compiled message paths would pay; with
  ``--plant-step`` process A also takes one step of the plant's compiled drive per hop (with
  ``--controller-step`` the last process one of the controller's compiled law), and
  with ``--spun-node`` each node is spun by the EventsExecutor in a thread while the step
  subscription sits on a hidden node nothing spins (how a node would be laid out);
* ``--extra K``: K more publishes per hop (``rosgraph_msgs/Clock``, as the plant's /clock next to
  LegState), each on its own topic that the next process subscribes to (``--extra-unsubscribed``:
  nobody does, so only the publish call is paid);
* ``--lean-node``: nodes without parameter services (7 fewer services in every wait set).
* ``--work-us A B ...``: each process spends that many microseconds of CPU (a busy loop) on
  each message it receives before it answers, process A first: a ring doing what the plant's
  and the controller's message paths cost (``bench_lockstep_cpu.py`` measures them), i.e. a
  lockstep with one message per step each way and nothing else on DDS.

The sequence number travels in ``header.stamp`` (byte offset 4 of the CDR in raw mode), so a
hop forwards it without deserializing. Each process waits until all its publishers and
subscriptions are matched, then A sends the first message (resent until the ring answers, in
case a match was reported before the reliable writer knew the reader: stale copies are dropped
by their sequence number), runs a warm-up, then times ``--repeats`` back-to-back windows of
``--seconds`` each. Reported: the median over windows of rounds per second, and the per-round
time distribution of all windows (median, p99 in µs). Every wait is bounded; the children die
with this process (PR_SET_PDEATHSIG) and are stopped on exit. Nothing here is a test.

Run: ``source tools/env.sh && python bench/bench_ring.py [--processes 2 3] [--seconds 5]
[--repeats 3] [--raw] [--executor single|events|compiled] [--plant-step] [--controller-step]
[--spun-node] [--extra K] [--variants] [--breakdown]
[--json PATH]``. ``--variants`` runs the whole matrix; ``--breakdown`` adds per-call costs
measured in one process (message build, (de)serialization, publish, executor dispatch).
Other benchmarks import :func:`measure_ring` (and :func:`measure_breakdown`).
"""
from __future__ import annotations

import argparse
import array
import json
import math
import os
import platform
import queue
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import IO, Any, Callable, Sequence

__all__ = ['measure_ring', 'measure_breakdown', 'variant_name', 'report_windows', 'main']

EXECUTORS = ('single', 'events', 'events_until', 'events_once', 'compiled')
STEP_NS = 1_000_000            # stamp of round k is k ms, as a 1 kHz lockstep step
KICK_PERIOD_S = 0.25           # resend of the first message until the ring answers
KICK_TIMEOUT_S = 10.0
DISCOVERY_TIMEOUT_S = 30.0     # start-up + matching of every endpoint, on a loaded machine
STAMP = struct.Struct('<iI')   # builtin_interfaces/Time right after the 4-byte CDR header
STAMP_OFFSET = 4


def variant_name(n_processes: int, *, raw: bool, executor: str, extra_publishes: int,
                 extra_subscribed: bool = True, lean_node: bool = False,
                 work_us: Sequence[float] = (), plant_step: bool = False,
                 spun_node: bool = False, controller_step: bool = False) -> str:
    """Key of one configuration in the JSON output, e.g. ``2proc_raw_single_extra1``."""
    name = f'{n_processes}proc_{"raw" if raw else "object"}_{executor}'
    if extra_publishes:
        name += f'_extra{extra_publishes}' + ('' if extra_subscribed else 'unsub')
    if work_us:
        name += '_work' + '-'.join(f'{w:g}' for w in work_us)
    if plant_step:
        name += '_plant'
    if controller_step:
        name += '_controller'
    if spun_node:
        name += '_spun'
    return name + ('_lean' if lean_node else '')


# ================================================================ child processes (one per node)

def _hop_types(n_processes: int) -> list[type]:
    """Message type published by process i (i = 0 is A)."""
    from stewart_interfaces.msg import ActuatorCurrents, LegState, PlatformMotion

    return [LegState] + [PlatformMotion] * (n_processes - 2) + [ActuatorCurrents]


def _builders(types: Sequence[type]) -> dict[type, Callable[[int], Any]]:
    """Build the message of stamp (ns) as the suite's nodes build it.

    As the plant, trajectory and controller do, so the object mode pays what they pay.
    """
    import numpy as np

    from stewart_ros import convert
    from stewart_interfaces.msg import ActuatorCurrents, LegState, PlatformMotion

    legs = np.linspace(0.60, 0.65, 6)
    six = np.linspace(-1.0, 1.0, 6)
    pose = np.array([0.01, -0.02, 0.03, 0.05, -0.04, 0.02])

    def leg_state(stamp_ns: int) -> LegState:
        return convert.legs_to_msg(stamp_ns, legs, six, six)

    def motion(stamp_ns: int) -> PlatformMotion:
        return convert.motion_to_msg(stamp_ns, pose, six, six, 0.9)

    def currents(stamp_ns: int) -> ActuatorCurrents:  # as ControllerNode._publish
        out = ActuatorCurrents()
        out.header.stamp = convert.stamp_from_ns(stamp_ns)
        out.header.frame_id = 'world'
        out.step = stamp_ns // STEP_NS
        out.total_a = [float(x) for x in six]
        out.feedforward_a = [float(x) for x in six]
        out.feedback_a = [float(x) for x in six]
        out.saturated = [bool(x > 0.9) for x in six]
        out.demanded_length_m = [float(x) for x in legs]
        out.demanded_velocity_m_s = [float(x) for x in six]
        out.demanded_force_n = [float(x) for x in six]
        out.feedforward_model = 'enhanced'
        return out

    table = {LegState: leg_state, PlatformMotion: motion, ActuatorCurrents: currents}
    return {t: table[t] for t in types}


def _die_with_parent() -> None:
    """Ask for a signal when the parent dies (in the child, before exec).

    Linux prctl PR_SET_PDEATHSIG, as stewart_sim.engines.procs.start_node does, so a killed
    benchmark leaves no ring running.
    SIGKILL rather than its SIGTERM: a ring child keeps nothing worth a clean exit, and one
    stuck in EventsExecutor.spin() ignores SIGTERM.
    """
    try:
        import ctypes

        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


def _emit(event: str, **fields: Any) -> None:
    """One JSON line on stdout: the only channel from a child to the parent."""
    sys.stdout.write(json.dumps({'event': event, **fields}) + '\n')
    sys.stdout.flush()


def _percentiles_us(durations_ns: Sequence[int]) -> dict[str, float]:
    import numpy as np

    if not durations_ns:
        return {}
    d = np.asarray(durations_ns, dtype=float) * 1e-3
    return {'median_us': float(np.median(d)), 'p90_us': float(np.percentile(d, 90)),
            'p99_us': float(np.percentile(d, 99)), 'max_us': float(d.max())}


class _Leader:
    """Process A: closes each round, starts the next, and times the windows.

    The round clock is the arrival of the message that closes a round; the hot path is a
    compare, a clock read and an append, the statistics wait until the last window is over.
    """

    def __init__(self, send: Callable[[int], None], warmup_s: float, seconds: float,
                 repeats: int) -> None:
        self._send = send
        self._warmup_ns = int(warmup_s * 1e9)
        self._window_ns = int(seconds * 1e9)
        self._repeats = repeats
        self.expected = 0
        self.first_round = threading.Event()
        self._phase = -1                      # -1 warm-up, 0..repeats-1 windows
        self._phase_end_ns = 0
        self._current: array.array[int] | None = None
        self._windows: list[array.array[int]] = []
        self._warmup_rounds = 0
        self.stale = 0
        self.done = False

    def on_seq(self, seq: int) -> None:
        if seq != self.expected or self.done:
            self.stale += 1                   # a resent first message that also came round
            return
        now = time.perf_counter_ns()
        if not self.first_round.is_set():
            self._phase_end_ns = now + self._warmup_ns
            self.first_round.set()
        elif now >= self._phase_end_ns:
            if self._current is not None:
                self._current.append(now)     # closes the window
            self._phase += 1
            _emit('phase', phase=self._phase, seq=seq)
            if self._phase == self._repeats:
                self.done = True
                self._report()
                return
            self._current = array.array('q', [now])
            self._windows.append(self._current)
            self._phase_end_ns = now + self._window_ns
        elif self._current is not None:
            self._current.append(now)
        else:
            self._warmup_rounds += 1
        self.expected = seq + 1
        self._send(seq + 1)

    def _report(self) -> None:
        report_windows(self._windows, self._warmup_rounds, self.stale)


def report_windows(stamps_per_window: Sequence[Sequence[int]], warmup_rounds: int,
                   stale: int) -> None:
    """Emit the leader's 'result': per window its rounds and per-round percentiles.

    Each window is the arrival times [ns] of the messages that closed its rounds.
    """
    windows = []
    durations: list[int] = []
    for stamps in stamps_per_window:
        rounds = len(stamps) - 1
        elapsed_ns = stamps[-1] - stamps[0]
        diffs = [b - a for a, b in zip(stamps, stamps[1:])]
        durations += diffs
        windows.append({'rounds': rounds, 'seconds': elapsed_ns * 1e-9,
                        'rounds_per_s': rounds / (elapsed_ns * 1e-9),
                        **_percentiles_us(diffs)})
    _emit('result', windows=windows, round=_percentiles_us(durations),
          warmup_rounds=warmup_rounds, stale=stale)


def _wait_matched(pubs: Sequence[Any], subs: Sequence[Any], timeout_s: float) -> bool:
    """Tell whether every publisher and every subscription has a matched peer.

    Both sides of each edge are checked, one in each process.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() > 0 for p in pubs) and \
                all(s.get_publisher_count() > 0 for s in subs):
            return True
        time.sleep(0.01)  # matching happens in the DDS threads: no spinning needed
    return False


def _child_main(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from stewart_ros import convert
    from stewart_ros.node import spin
    from stewart_ros.topics import QOS_STREAM

    i, n = args.index, args.processes
    types = _hop_types(n)
    out_type, in_type = types[i], types[(i - 1) % n]
    build = _builders([out_type])[out_type]
    rclpy.init()
    node = rclpy.create_node(f'bench_ring_{i}', start_parameter_services=not args.lean_node)
    pub = node.create_publisher(out_type, f'/bench_ring/hop{i}', QOS_STREAM)
    extra_pubs = [node.create_publisher(Clock, f'/bench_ring/extra{i}_{k}', QOS_STREAM)
                  for k in range(args.extra)]
    if args.executor == 'compiled':
        return _compiled_child(args, node, pub, in_type, build)
    leader: _Leader | None = None
    send: Callable[[int], None]

    if args.raw:
        template = serialize_message(build(0))
        head, tail = template[:STAMP_OFFSET], template[STAMP_OFFSET + STAMP.size:]
        clock_bytes = serialize_message(Clock())

        def send_stamp(stamp_bytes: bytes) -> None:
            for p in extra_pubs:
                p.publish(clock_bytes)
            pub.publish(head + stamp_bytes + tail)

        def send(seq: int) -> None:
            ns = seq * STEP_NS
            send_stamp(STAMP.pack(ns // 1_000_000_000, ns % 1_000_000_000))

        def on_message(data: bytes) -> None:
            if leader is not None:
                sec, nsec = STAMP.unpack_from(data, STAMP_OFFSET)
                leader.on_seq((sec * 1_000_000_000 + nsec) // STEP_NS)
            else:
                send_stamp(data[STAMP_OFFSET:STAMP_OFFSET + STAMP.size])
    else:
        def send_ns(stamp_ns: int) -> None:
            for p in extra_pubs:
                p.publish(Clock(clock=convert.stamp_from_ns(stamp_ns)))  # as the plant does
            pub.publish(build(stamp_ns))

        def send(seq: int) -> None:
            send_ns(seq * STEP_NS)

        def on_message(msg: Any) -> None:
            stamp_ns = convert.ns_from_stamp(msg.header.stamp)
            if leader is not None:
                leader.on_seq(stamp_ns // STEP_NS)
            else:
                send_ns(stamp_ns)

    if i == 0:
        leader = _Leader(send, args.warmup_seconds, args.seconds, args.repeats)
    work_ns = int(args.work_us[i] * 1e3) if i < len(args.work_us) else 0
    if work_ns > 0:
        answer = on_message

        def on_message(data: Any) -> None:  # noqa: F811 - the same callback after the work
            end = time.perf_counter_ns() + work_ns
            while time.perf_counter_ns() < end:
                pass
            answer(data)
    sub = node.create_subscription(in_type, f'/bench_ring/hop{(i - 1) % n}', on_message,
                                   QOS_STREAM, raw=args.raw)
    extra_subs = []
    if not args.extra_unsubscribed:
        extra_subs = [node.create_subscription(Clock, f'/bench_ring/extra{(i - 1) % n}_{k}',
                                               lambda _msg: None, QOS_STREAM, raw=args.raw)
                      for k in range(args.extra)]
    t0 = time.monotonic()
    if not _wait_matched([pub, *(extra_pubs if extra_subs else [])], [sub, *extra_subs],
                         args.discovery_timeout):
        _emit('discovery_timeout')
        return 3
    from rclpy.utilities import get_rmw_implementation_identifier

    _emit('ready', discovery_s=time.monotonic() - t0, rmw=get_rmw_implementation_identifier())
    if leader is not None:
        if sys.stdin.readline().strip() != 'go':  # EOF: the parent gave up
            return 4
        threading.Thread(target=_kick, args=(leader, send), daemon=True).start()
    try:
        if args.executor == 'single':
            os.environ['STEWART_EXECUTOR'] = 'single'      # the suite's spin(), Python executor
            spin(node)
        else:
            _spin_events(node, args.executor)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _compiled_child(args: argparse.Namespace, node: Any, pub: Any, in_type: type,
                    build: Callable[[int], Any]) -> int:
    """Run a ring process whose hops run in one compiled loop on rcl (``ring_compiled``)."""
    import rclpy
    from rclpy.serialization import serialize_message
    from rclpy.utilities import get_rmw_implementation_identifier

    import ring_compiled

    from stewart_ros.topics import QOS_STREAM

    i, n = args.index, args.processes
    # Never spun: the compiled loop takes its messages (the callback never runs). With
    # --spun-node, as a node would be laid out: the node (its parameter services, the step
    # publisher) spun by the EventsExecutor in a thread of its own, the step subscription on
    # a hidden second node that nothing spins.
    steps_node = node
    if args.spun_node:
        steps_node = rclpy.create_node(f'_bench_ring_{i}_steps', start_parameter_services=False)
        threading.Thread(target=_spin_events, args=(node, 'events_until'), daemon=True).start()
    sub = steps_node.create_subscription(in_type, f'/bench_ring/hop{(i - 1) % n}',
                                         lambda _m: None, QOS_STREAM, raw=True)

    def ready() -> bool:
        t0 = time.monotonic()
        if not _wait_matched([pub], [sub], args.discovery_timeout):
            _emit('discovery_timeout')
            return False
        _emit('ready', discovery_s=time.monotonic() - t0,
              rmw=get_rmw_implementation_identifier())
        return True

    try:
        return ring_compiled.run(args, node, pub, sub, serialize_message(build(0)), _emit, ready)
    finally:
        if steps_node is not node:
            steps_node.destroy_node()
        rclpy.try_shutdown()   # ends the executor's thread (its node is destroyed with it)
        node.destroy_node()


def _spin_events(node: Any, mode: str) -> None:
    """Spin with rclpy.experimental.EventsExecutor, as the suite's spin() but C++.

    'events' calls spin() (rclpy 7.1.5: it stalls, see the module docstring); 'events_until'
    spins inside spin_until_future_complete with a long timeout, one C++ loop that does return
    control; 'events_once' calls spin_once in a Python loop.
    """
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future

    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    forever = Future()
    node.context.on_shutdown(lambda: forever.set_result(None))  # SIGINT ends the wait
    try:
        if mode == 'events':
            executor.spin()
        elif mode == 'events_until':
            while node.context.ok():
                executor.spin_until_future_complete(forever, timeout_sec=3600.0)
        else:
            while node.context.ok():
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()


def _kick(leader: _Leader, send: Callable[[int], None]) -> None:
    """Send message 0 until it has come round; a thread, so A spins as the suite's nodes do."""
    attempts = 0
    deadline = time.monotonic() + KICK_TIMEOUT_S
    while time.monotonic() < deadline:
        send(0)
        attempts += 1
        if leader.first_round.wait(KICK_PERIOD_S):
            _emit('first_round', kick_attempts=attempts)
            return
    _emit('no_first_round', kick_attempts=attempts)


def _breakdown_main(args: argparse.Namespace) -> int:
    """Per-call costs in one process, in µs (median of 20 blocks of ``--calls`` / 20 calls)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock

    from stewart_ros.topics import QOS_STREAM

    types = _hop_types(3)
    builders = _builders(types)
    block = max(1, args.calls // 20)

    def per_call_us(fn: Callable[[], object]) -> float:
        samples = []
        for _ in range(20):
            t = time.perf_counter_ns()
            for _ in range(block):
                fn()
            samples.append((time.perf_counter_ns() - t) / block * 1e-3)
        return statistics.median(samples)

    costs: dict[str, float] = {}
    rclpy.init()
    node = rclpy.create_node('bench_ring_breakdown')
    for t in types:
        name = t.__name__
        build = builders[t]
        msg = build(STEP_NS)
        data = serialize_message(msg)
        pub = node.create_publisher(t, f'/bench_ring/breakdown_{name}', QOS_STREAM)
        costs[f'{name}_build_us'] = per_call_us(lambda: build(STEP_NS))
        costs[f'{name}_serialize_us'] = per_call_us(lambda: serialize_message(msg))
        costs[f'{name}_deserialize_us'] = per_call_us(lambda: deserialize_message(data, t))
        costs[f'{name}_publish_object_unmatched_us'] = per_call_us(lambda: pub.publish(msg))
        costs[f'{name}_publish_bytes_unmatched_us'] = per_call_us(lambda: pub.publish(data))
        costs[f'{name}_bytes'] = len(data)
    clock_pub = node.create_publisher(Clock, '/bench_ring/breakdown_clock', QOS_STREAM)
    costs['Clock_build_and_publish_unmatched_us'] = per_call_us(
        lambda: clock_pub.publish(Clock()))
    # One spin_once dispatch of a ready guard condition: the Python executor's cost per
    # callback (wait-set rebuild + wait + dispatch), with and without the parameter services;
    # the two take turns in blocks, so a changing load hits both alike.
    dispatchers: dict[str, Callable[[], None]] = {}
    cleanup: list[Callable[[], None]] = []
    for label, lean in (('default_node', False), ('lean_node', True)):
        n = rclpy.create_node(f'bench_ring_breakdown_{label}', start_parameter_services=not lean)
        gc = n.create_guard_condition(lambda: None)
        ex = SingleThreadedExecutor(context=n.context)
        ex.add_node(n)

        def dispatch(gc: Any = gc, ex: SingleThreadedExecutor = ex) -> None:
            gc.trigger()
            ex.spin_once(timeout_sec=1.0)

        dispatchers[label] = dispatch
        cleanup += [ex.shutdown, n.destroy_node]
    samples: dict[str, list[float]] = {label: [] for label in dispatchers}
    for _ in range(20):
        for label, dispatch in dispatchers.items():
            t = time.perf_counter_ns()
            for _ in range(block):
                dispatch()
            samples[label].append((time.perf_counter_ns() - t) / block * 1e-3)
    for label, values in samples.items():
        costs[f'single_executor_dispatch_{label}_us'] = statistics.median(values)
    for fn in cleanup:
        fn()
    node.destroy_node()
    rclpy.try_shutdown()
    _emit('breakdown', costs=costs)
    return 0


# =============================================================== parent: starts and reads the ring

def _spawn(role_args: list[str], env: dict[str, str], stdin: int | None) -> tuple[
        subprocess.Popen[str], IO[bytes]]:
    err = tempfile.TemporaryFile()  # noqa: SIM115 (closed by the caller)
    popen = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), *role_args],
                             env=env, stdin=stdin, stdout=subprocess.PIPE, stderr=err,
                             text=True, preexec_fn=_die_with_parent)
    return popen, err


def _read_lines(index: int, stream: IO[str], out: queue.Queue[tuple[int, Any]]) -> None:
    for line in stream:
        try:
            out.put((index, json.loads(line)))
        except json.JSONDecodeError:
            out.put((index, {'event': 'text', 'text': line.rstrip()}))
    out.put((index, None))  # EOF: the child ended


def _stop_all(popens: Sequence[subprocess.Popen[str]]) -> list[int]:
    """SIGINT (clean rclpy shutdown), then SIGTERM, then SIGKILL, each to all at once."""
    for sig, wait_s in ((signal.SIGINT, 5.0), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
        alive = [p for p in popens if p.poll() is None]
        for p in alive:
            p.send_signal(sig)
        deadline = time.monotonic() + wait_s
        for p in alive:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
    return [p.wait() for p in popens]


def _tail(err: IO[bytes], lines: int = 8) -> str:
    err.seek(0)
    return '\n'.join(err.read().decode(errors='replace').splitlines()[-lines:])


def _run_children(role_args: list[list[str]], domain_id: int | None,
                  on_event: Callable[[int, dict[str, Any], list[subprocess.Popen[str]]],
                                     str | None],
                  timeout_s: float) -> tuple[str, list[subprocess.Popen[str]], list[int], str]:
    """Run one child per argument list until ``on_event`` returns a status or time is up.

    Their JSON lines go to ``on_event`` until it returns a status ('ok', or 'stalled' /
    'failed' to give up early) or ``timeout_s`` passes; the children are always stopped.
    Returns (status, popens, exit codes, message).
    """
    from stewart_sim.engines.procs import allocate_domain_id, ros_environment

    hold = None
    if domain_id is None:
        domain_id, hold = allocate_domain_id()
    env = ros_environment(domain_id=domain_id)
    events: queue.Queue[tuple[int, Any]] = queue.Queue()
    popens: list[subprocess.Popen[str]] = []
    errs: list[IO[bytes]] = []
    status, message = 'stalled', ''
    try:
        for k, argv in enumerate(role_args):
            popen, err = _spawn(argv, env, subprocess.PIPE if k == 0 else subprocess.DEVNULL)
            popens.append(popen)
            errs.append(err)
            threading.Thread(target=_read_lines, args=(k, popen.stdout, events),
                             daemon=True).start()
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                message = f'no result within {timeout_s:.0f} s'
                break
            try:
                k, event = events.get(timeout=remaining)
            except queue.Empty:
                continue
            if event is None:
                code = popens[k].wait()
                status = 'failed'
                message = f'child {k} ended early (exit {code}): {_tail(errs[k])}'
                break
            verdict = on_event(k, event, popens)
            if verdict is not None:
                status = verdict
                if status != 'ok':
                    message = f'child {k}: {event["event"]}'
                break
    finally:
        codes = _stop_all(popens)
        if status != 'ok' and not message:
            message = _tail(errs[0])
        for err in errs:
            err.close()
        if hold is not None:
            hold.__exit__(None, None, None)  # release the domain ID
    return status, popens, codes, message


def measure_ring(n_processes: int, seconds: float = 5.0, *, raw: bool = False,
                 executor: str = 'single', extra_publishes: int = 0,
                 extra_subscribed: bool = True, lean_node: bool = False, repeats: int = 3,
                 warmup_seconds: float = 1.0, domain_id: int | None = None,
                 work_us: Sequence[float] = (), plant_step: bool = False,
                 spun_node: bool = False, controller_step: bool = False) -> dict[str, Any]:
    """Run one ring of ``n_processes`` rclpy processes and return its figures.

    Parameters are those of the command line (see the module docstring); ``domain_id`` None
    takes a free ROS domain with domain_coordinator for the duration of the call. This process
    itself does not use rclpy.

    Returns
    -------
    dict
        ``status`` ('ok', 'stalled' or 'failed', with ``message``), ``rounds_per_s`` (median
        over the windows; None unless ok), ``windows`` (rounds, seconds, rounds_per_s and
        per-round percentiles of each), ``round`` (per-round median_us, p90_us, p99_us,
        max_us over all windows), ``hop_us`` (median round / processes), the configuration,
        ``discovery_s``, ``first_round`` (kick attempts), ``rmw``, ``load_average_before`` /
        ``_after`` (os.getloadavg()), ``child_pids`` and ``child_exit_codes``.
    """
    if n_processes < 2:
        raise ValueError(f'a ring needs at least 2 processes, got {n_processes}')
    if executor not in EXECUTORS:
        raise ValueError(f'executor must be one of {EXECUTORS}, got {executor!r}')
    if executor == 'compiled' and (not raw or extra_publishes):
        raise ValueError('the compiled ring passes raw CDR (raw=True) and no extra messages')
    if (plant_step or controller_step or spun_node) and executor != 'compiled':
        raise ValueError('plant_step, controller_step and spun_node need the compiled ring '
                         '(executor="compiled")')
    common = ['--processes', str(n_processes), '--seconds', str(seconds), '--repeats',
              str(repeats), '--warmup-seconds', str(warmup_seconds), '--executor', executor,
              '--extra', str(extra_publishes), '--discovery-timeout', str(DISCOVERY_TIMEOUT_S)]
    common += ['--raw'] * raw + ['--extra-unsubscribed'] * (not extra_subscribed)
    common += ['--lean-node'] * lean_node
    if work_us:
        common += ['--work-us', *(str(float(w)) for w in work_us)]
    common += ['--plant-step'] * plant_step + ['--spun-node'] * spun_node
    common += ['--controller-step'] * controller_step
    result: dict[str, Any] = {
        'n_processes': n_processes, 'raw': raw, 'executor': executor,
        'extra_publishes': extra_publishes, 'extra_subscribed': extra_subscribed,
        'lean_node': lean_node, 'work_us': [float(w) for w in work_us],
        'plant_step': plant_step, 'controller_step': controller_step, 'spun_node': spun_node,
        'seconds': seconds, 'repeats': repeats,
        'warmup_seconds': warmup_seconds, 'load_average_before': list(os.getloadavg()),
        'rounds_per_s': None, 'progress': []}
    ready: dict[int, float] = {}
    t_start = time.monotonic()

    def on_event(k: int, event: dict[str, Any],
                 popens: list[subprocess.Popen[str]]) -> str | None:
        kind = event.get('event')
        if kind == 'ready':
            ready[k] = event['discovery_s']
            result['rmw'] = event.get('rmw')
            if len(ready) == n_processes:
                result['startup_s'] = time.monotonic() - t_start
                result['discovery_s'] = max(ready.values())
                assert popens[0].stdin is not None
                popens[0].stdin.write('go\n')
                popens[0].stdin.flush()
        elif kind == 'result':
            result.update(windows=event['windows'], round=event['round'],
                          warmup_rounds=event['warmup_rounds'], stale_messages=event['stale'])
            return 'ok'
        elif kind == 'first_round':
            result['first_round'] = {'kick_attempts': event['kick_attempts'],
                                     'seconds': time.monotonic() - t_start}
        else:
            result['progress'].append({'child': k, **event})  # phases, timeouts, stray text
            if kind == 'no_first_round':
                return 'stalled'   # the ring never closed: no need to wait for the deadline
            if kind == 'discovery_timeout':
                return 'failed'
        return None

    timeout_s = DISCOVERY_TIMEOUT_S + KICK_TIMEOUT_S + warmup_seconds + repeats * seconds + 15.0
    status, popens, codes, message = _run_children(
        [['--role', 'child', '--index', str(k), *common] for k in range(n_processes)],
        domain_id, on_event, timeout_s)
    result.update(status=status, message=message, child_pids=[p.pid for p in popens],
                  child_exit_codes=codes, load_average_after=list(os.getloadavg()))
    if status == 'ok':
        result['rounds_per_s'] = statistics.median(w['rounds_per_s'] for w in result['windows'])
        result['hop_us'] = result['round']['median_us'] / n_processes
    return result


def measure_breakdown(calls: int = 4000, domain_id: int | None = None) -> dict[str, Any]:
    """Per-call costs (µs) of the pieces of a hop, measured in one child process."""
    out: dict[str, Any] = {'load_average_before': list(os.getloadavg())}

    def on_event(_k: int, event: dict[str, Any],
                 _popens: list[subprocess.Popen[str]]) -> str | None:
        if event.get('event') == 'breakdown':
            out['costs'] = event['costs']
            return 'ok'
        return None

    status, _, _, message = _run_children([['--role', 'breakdown', '--calls', str(calls)]],
                                          domain_id, on_event, 120.0)
    out.update(status=status, message=message, load_average_after=list(os.getloadavg()))
    return out


# ================================================================ command line

def _matrix(processes: Sequence[int]) -> list[dict[str, Any]]:
    """Return the --variants set, per ring size.

    Each differs from the baseline in one thing, plus the leanest Python configuration.
    """
    base = dict(raw=False, executor='single', extra_publishes=0, extra_subscribed=True,
                lean_node=False)
    changes: list[dict[str, Any]] = [
        {}, {'raw': True}, {'executor': 'events_until'},
        {'raw': True, 'executor': 'events_until'}, {'executor': 'events_once'},
        {'extra_publishes': 1}, {'extra_publishes': 1, 'extra_subscribed': False},
        {'lean_node': True}, {'raw': True, 'lean_node': True}]
    configs = [{'n_processes': n, **base, **c} for n in processes for c in changes]
    # EventsExecutor.spin() stalls (module docstring): shown once, it costs ~20 s to find out.
    return configs + [{'n_processes': processes[0], **base, 'executor': 'events'}]


def _combine(results: list[dict[str, Any]]) -> dict[str, Any]:
    """One configuration measured in several passes: its windows pooled (one pass: as is)."""
    if len(results) == 1:
        return results[0]
    ok = [r for r in results if r['status'] == 'ok']
    windows = [w for r in ok for w in r['windows']]
    combined: dict[str, Any] = {
        'status': 'ok' if len(ok) == len(results) else results[-1]['status'],
        'message': '; '.join(r['message'] for r in results if r['message']),
        'n_processes': results[0]['n_processes'], 'passes': results, 'windows': windows,
        'load_average_before': [statistics.median(r['load_average_before'][i] for r in results)
                                for i in range(3)],
        'rounds_per_s': statistics.median(w['rounds_per_s'] for w in windows) if ok else None}
    if ok:
        combined['round'] = {key: statistics.median(r['round'][key] for r in ok)
                             for key in ('median_us', 'p90_us', 'p99_us', 'max_us')}
        combined['hop_us'] = combined['round']['median_us'] / combined['n_processes']
    return combined


def _fmt(value: float | None, spec: str = '.0f') -> str:
    return '—' if value is None or not math.isfinite(value) else format(value, spec)


def _print_row(name: str, r: dict[str, Any]) -> None:
    rnd = r.get('round', {})
    windows = ' '.join(_fmt(w['rounds_per_s']) for w in r.get('windows', []))
    load = r['load_average_before'][0]
    note = '' if r['status'] == 'ok' else f"  {r['status'].upper()}: {r['message'][:120]}"
    print(f'{name:34s} {_fmt(r["rounds_per_s"]):>8s} {_fmt(rnd.get("median_us")):>8s} '
          f'{_fmt(rnd.get("p99_us")):>8s} {_fmt(r.get("hop_us")):>7s} {load:5.2f}  '
          f'[{windows}]{note}', flush=True)


def _machine() -> dict[str, Any]:
    model = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    from importlib.metadata import PackageNotFoundError, version

    try:
        rclpy_version = version('rclpy')
    except PackageNotFoundError:
        rclpy_version = 'unknown'
    return {'hostname': platform.node(), 'platform': platform.platform(), 'cpu': model,
            'cpu_count': os.cpu_count(), 'python': platform.python_version(),
            'rclpy': rclpy_version}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--role', choices=('parent', 'child', 'breakdown'), default='parent',
                        help=argparse.SUPPRESS)
    parser.add_argument('--index', type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument('--discovery-timeout', type=float, default=DISCOVERY_TIMEOUT_S,
                        help=argparse.SUPPRESS)
    parser.add_argument('--calls', type=int, default=4000, help=argparse.SUPPRESS)
    parser.add_argument('--processes', type=int, nargs='+', default=[2, 3],
                        help='ring sizes to run (default: 2 3)')
    parser.add_argument('--seconds', type=float, default=5.0, help='length of one timed window')
    parser.add_argument('--repeats', type=int, default=3, help='timed windows per ring')
    parser.add_argument('--warmup-seconds', type=float, default=1.0, help='untimed rounds first')
    parser.add_argument('--raw', action='store_true', help='publish bytes, subscribe raw=True')
    parser.add_argument('--executor', choices=EXECUTORS, default='single',
                        help='SingleThreadedExecutor (suite) or rclpy.experimental.EventsExecutor')
    parser.add_argument('--extra', type=int, default=0, help='extra Clock publishes per hop')
    parser.add_argument('--extra-unsubscribed', action='store_true',
                        help='nobody subscribes the extra topics')
    parser.add_argument('--work-us', type=float, nargs='+', default=[],
                        help='CPU work per received message, per process, A first [us]')
    parser.add_argument('--spun-node', action='store_true',
                        help='with --executor compiled: the node spun in a thread, the step '
                        'subscription on a hidden node')
    parser.add_argument('--controller-step', action='store_true',
                        help='with --executor compiled: the last process takes a controller '
                        'step per hop')
    parser.add_argument('--plant-step', action='store_true',
                        help='with --executor compiled: A takes a plant drive step per hop')
    parser.add_argument('--lean-node', action='store_true',
                        help='nodes without parameter services')
    parser.add_argument('--variants', action='store_true', help='run the whole variant matrix')
    parser.add_argument('--passes', type=int, default=1,
                        help='run all configurations this many times, alternating the order')
    parser.add_argument('--breakdown', action='store_true', help='add per-call costs')
    parser.add_argument('--json', type=Path, help='write the results here')
    args = parser.parse_args(argv)
    if args.role == 'child':
        args.processes = args.processes[0]
        return _child_main(args)
    if args.role == 'breakdown':
        return _breakdown_main(args)

    configs = _matrix(args.processes) if args.variants else [
        {'n_processes': n, 'raw': args.raw, 'executor': args.executor,
         'extra_publishes': args.extra, 'extra_subscribed': not args.extra_unsubscribed,
         'lean_node': args.lean_node, 'work_us': tuple(args.work_us),
         'plant_step': args.plant_step, 'controller_step': args.controller_step,
         'spun_node': args.spun_node}
        for n in args.processes]
    report: dict[str, Any] = {
        'date': datetime.now(timezone.utc).isoformat(timespec='seconds'),
        'machine': _machine(), 'load_average': list(os.getloadavg()),
        'settings': {'seconds': args.seconds, 'repeats': args.repeats, 'passes': args.passes,
                     'warmup_seconds': args.warmup_seconds}, 'variants': {}}
    print(f'ring over DDS: {args.repeats} x {args.seconds:g} s per configuration, '
          f'load average {" ".join(f"{x:.2f}" for x in os.getloadavg())}, '
          f'{os.cpu_count()} CPUs')
    print(f'{"configuration":34s} {"rounds/s":>8s} {"med µs":>8s} {"p99 µs":>8s} '
          f'{"hop µs":>7s} {"load":>5s}  [rounds/s per window]')
    runs: dict[str, list[dict[str, Any]]] = {}
    for k in range(args.passes):
        # Later passes run the configurations in reverse order, so that a load that drifts
        # during the run does not always favour the same ones.
        for config in configs if k % 2 == 0 else configs[::-1]:
            if k > 0 and config['executor'] == 'events':
                continue  # its stall needs showing once
            name = variant_name(**config)
            result = measure_ring(seconds=args.seconds, repeats=args.repeats,
                                  warmup_seconds=args.warmup_seconds, **config)
            runs.setdefault(name, []).append(result)
            _print_row(name if args.passes == 1 else f'{name} #{k + 1}', result)
    for config in configs:
        name = variant_name(**config)
        report['variants'][name] = combined = _combine(runs[name])
        # Top-level figures: the first configuration of each size (the baseline with --variants).
        report.setdefault(f'ring_{config["n_processes"]}proc_rounds_per_s',
                          combined['rounds_per_s'])
    if args.passes > 1:
        print(f'\nover {args.passes} passes (median of all windows; median of the passes\' '
              'per-round median and p99):')
        for name, combined in report['variants'].items():
            _print_row(name, combined)
    if args.breakdown:
        breakdown = measure_breakdown(args.calls)
        report['breakdown'] = breakdown
        print(f'\nper-call costs in one process (µs; load '
              f'{breakdown["load_average_before"][0]:.2f}):')
        for key, value in breakdown.get('costs', {}).items():
            print(f'  {key:48s} {value:8.1f}')
        if breakdown['status'] != 'ok':
            print(f'  breakdown {breakdown["status"]}: {breakdown["message"]}')
    report['load_average_end'] = list(os.getloadavg())
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + '\n')
        print(f'wrote {args.json}')
    return 0 if all(r['status'] == 'ok' for r in report['variants'].values()) else 1


if __name__ == '__main__':
    raise SystemExit(main())
