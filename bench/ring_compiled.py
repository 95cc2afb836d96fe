"""The ring's hop as one compiled loop on rcl: ``bench_ring.py --executor compiled``.

What a lockstep hop costs when no Python runs per message: a numba loop (GIL released) waits,
takes, answers and publishes through ``stewart_ros.rcl_direct`` (the rcl calls rclpy makes),
on endpoints rclpy created on a node no executor spins. With ``--plant-step`` process A (the
plant's side: it answers currents with a LegState) also takes one step of the plant's compiled
drive (``stewart_sim.plant.core.PlantCore``, the node's own core, default parameters) per hop,
so the ring is a lockstep with compiled message paths and the real plant physics. With
``--controller-step`` the last process (the controller's side) takes one step of the
controller's compiled law per hop (``stewart_control.controller.compiled_step``, default
parameters, the neutral demand and readings, the pose estimate every 10 steps as the node
monitors); either side can also spend ``--work-us`` (a busy wait on the steady clock).

The sequence number travels in ``header.stamp`` as in the Python modes (k ms for round k);
process A drops stale copies of the first message, which it resends every 0.25 s until the
ring answers. Results are reported in the same JSON lines as ``bench_ring._Leader``.
"""
from __future__ import annotations

import array
from typing import Any, Callable

import numpy as np
from numba import njit

from stewart_control.controller import compiled_step
from stewart_ros import rcl_direct
from stewart_sim.plant.drive_kernel import DRIVE_OUT_ROWS, plant_drive_step

STEP_NS = 1_000_000            # round k is stamped k ms, as in bench_ring
STAMP_OFFSET = 4               # builtin_interfaces/Time after the 4-byte CDR header
POLL_NS = 100_000_000          # the follower returns to Python this often (SIGINT, shutdown)
KICK_PERIOD_NS = 250_000_000
KICK_TIMEOUT_NS = 10_000_000_000
NO_FIRST_ROUND = -1            # _lead's status when the ring never answered the kick
STALLED = -2                   # ... when no message came for a second mid-run


@njit(nogil=True)
def _get_u32(buf: np.ndarray, offset: int) -> int:
    return (buf[offset] | (np.int64(buf[offset + 1]) << 8) | (np.int64(buf[offset + 2]) << 16)
            | (np.int64(buf[offset + 3]) << 24))


@njit(nogil=True)
def _put_u32(buf: np.ndarray, offset: int, value: int) -> None:
    for k in range(4):
        buf[offset + k] = (value >> (8 * k)) & 0xFF


@njit(nogil=True)
def _seq(buf: np.ndarray) -> int:
    return (_get_u32(buf, STAMP_OFFSET) * 1_000_000_000 + _get_u32(buf, STAMP_OFFSET + 4)) \
        // STEP_NS


@njit(nogil=True)
def _stamp(buf: np.ndarray, seq: int) -> None:
    ns = seq * STEP_NS
    _put_u32(buf, STAMP_OFFSET, ns // 1_000_000_000)
    _put_u32(buf, STAMP_OFFSET + 4, ns % 1_000_000_000)


MONITOR_EVERY = 10              # the controller node's default monitor_every [steps]


@njit(nogil=True)
def _work(clock: np.ndarray, work_ns: int, plant: tuple, ctrl: tuple) -> int:
    """Do the hop's work: the plant's and the controller's steps if on, then ``work_ns`` busy.

    ``plant[0]`` and ``ctrl[0]`` say which steps this process takes.
    """
    on, step, pose, twist, accel, lengths, rates, k = ctrl
    if on:
        compiled_step(step[0] * 1e-3, pose, twist, accel, lengths, rates, True, True,
                      step[0] % MONITOR_EVERY == 0, k.legs, k.constants, k.config, k.state,
                      k.output, k.scratch)
        step[0] += 1
    run, x, cmd, h, substeps, legs, constants, workspace, drive, state, out = plant
    if run:
        status = plant_drive_step(x, cmd, h, substeps, legs, constants, workspace, drive,
                                  state, out, True, True, True)
        if status != 0:
            return status
    if work_ns > 0:
        end = rcl_direct.steady_ns(clock) + work_ns
        while rcl_direct.steady_ns(clock) < end:
            pass
    return 0


@njit(nogil=True)
def _lead(port: tuple, first: int, end_ns: int, stamps: np.ndarray, clock: np.ndarray,
          work_ns: int, plant: tuple, ctrl: tuple, kick: bool) -> tuple:
    """Close rounds from ``first`` until ``end_ns``: (rounds closed, stale copies, status).

    Each round closed puts its arrival time [ns] in ``stamps`` and sends the next round.
    """
    addresses, words, inbox, outbox, length = port
    if kick:
        _stamp(outbox, first)
        rcl_direct.publish(addresses, words, length)
    started = rcl_direct.steady_ns(clock)
    closed, stale, expected = 0, 0, first
    while closed < stamps.size:
        got = rcl_direct.take(addresses, words, KICK_PERIOD_NS if kick else 1_000_000_000)
        if got < 0:
            return closed, stale, got
        if got == 0:
            if not kick or rcl_direct.steady_ns(clock) - started > KICK_TIMEOUT_NS:
                return closed, stale, NO_FIRST_ROUND if kick else STALLED
            rcl_direct.publish(addresses, words, length)        # the kick again
            continue
        if _seq(inbox) != expected:
            stale += 1
            continue
        kick = False
        now = rcl_direct.steady_ns(clock)
        stamps[closed] = now
        closed += 1
        expected += 1
        status = _work(clock, work_ns, plant, ctrl)
        if status != 0:
            return closed, stale, 1000 + status
        _stamp(outbox, expected)
        rcl_direct.publish(addresses, words, length)
        if now >= end_ns:
            break
    return closed, stale, 0


@njit(nogil=True)
def _follow(port: tuple, clock: np.ndarray, work_ns: int, plant: tuple, ctrl: tuple,
            poll_ns: int) -> int:
    """Answer every message for ``poll_ns``: the stamp forwarded, after the hop's work."""
    addresses, words, inbox, outbox, length = port
    end = rcl_direct.steady_ns(clock) + poll_ns
    while rcl_direct.steady_ns(clock) < end:
        got = rcl_direct.take(addresses, words, poll_ns)
        if got < 0:
            return got
        if got == 0:
            continue
        status = _work(clock, work_ns, plant, ctrl)
        if status != 0:
            return 1000 + status
        for k in range(STAMP_OFFSET, STAMP_OFFSET + 8):
            outbox[k] = inbox[k]
        rcl_direct.publish(addresses, words, length)
    return 0


def _cores(plant_on: bool, ctrl_on: bool) -> tuple[tuple, tuple]:
    """Return the plant's drive step and the controller's step arguments, default parameters.

    Each tuple starts with whether this process takes that step. The plant's are its node's
    core's: zero currents every step, so the platform sinks from its neutral pose (~0.2 m in
    0.5 s) until the drive's soft stroke limits hold it; a held step costs what a free one
    does (11.7-12.1 against 11.3-11.7 us in a hot loop), and the bench needs the cost, not a
    motion. The controller's: the neutral pose demanded and the plant's readings there, so
    every term of the law is computed each step (the feedback is then zero); its step
    counter comes first.
    """
    from stewart_control.config import ControllerConfig
    from stewart_control.controller import Controller
    from stewart_model.geometry import build_platform
    from stewart_model.params import default_params
    from stewart_sim.plant.core import PlantCore

    platform = build_platform(default_params())
    core = PlantCore(platform)
    readings = core.measurement                          # at the neutral pose, before a step
    x, h, substeps, legs, constants, workspace, drive, state = core.kernel_arrays()
    plant = (plant_on, x, np.zeros(6), h, substeps, legs, constants, workspace, drive, state,
             np.zeros((DRIVE_OUT_ROWS, 6)))
    kernel = Controller(platform, ControllerConfig.from_params(platform.params)).kernel
    ctrl = (ctrl_on, np.zeros(1, np.int64), np.zeros(6), np.zeros(6), np.zeros(6),
            readings.length_m.copy(), readings.velocity_m_s.copy(), kernel)
    return plant, ctrl


def run(args: Any, node: Any, pub: Any, sub: Any, template: bytes,
        emit: Callable[..., None], ready: Callable[[], bool]) -> int:
    """One ring process (``args`` of bench_ring's child); returns its exit code."""
    import sys

    plant, ctrl = _cores(args.index == 0 and args.plant_step,
                         args.index == args.processes - 1 and args.controller_step)
    work_ns = int(args.work_us[args.index] * 1e3) if args.index < len(args.work_us) else 0
    with rcl_direct.SerializedPort(node.context, sub, pub) as ports:
        ports.outbox[:len(template)] = np.frombuffer(template, np.uint8)
        port = (ports.addresses, ports.words, ports.inbox, ports.outbox, len(template))
        clock = np.zeros(1, np.int64)
        # Compile before reporting ready; these calls return at once, sending nothing.
        _follow(port, clock, 0, plant, ctrl, 0)
        _lead(port, 0, 0, np.zeros(0, np.int64), clock, 0, plant, ctrl, False)
        if not ready():
            return 3
        if args.index != 0:
            while node.context.ok():
                status = _follow(port, clock, work_ns, plant, ctrl, POLL_NS)
                if status != 0:
                    emit('error', status=status)
                    return 5
            return 0
        if sys.stdin.readline().strip() != 'go':
            return 4
        return _leader(args, port, clock, work_ns, (plant, ctrl), emit)


def _leader(args: Any, port: tuple, clock: np.ndarray, work_ns: int, cores: tuple,
            emit: Callable[..., None]) -> int:
    from bench_ring import report_windows

    capacity = int(max(args.seconds, args.warmup_seconds) * 200_000) + 16  # 200k rounds/s
    seq, windows, stale_total, warmup_rounds = 0, [], 0, 0
    for phase in range(-1, args.repeats):
        stamps = np.zeros(capacity, np.int64)
        seconds = args.warmup_seconds if phase < 0 else args.seconds
        end_ns = rcl_direct.steady_ns(clock) + int(seconds * 1e9)
        closed, stale, status = _lead(port, seq, end_ns, stamps, clock, work_ns, *cores,
                                      phase < 0)
        stale_total += stale
        if status == NO_FIRST_ROUND:
            emit('no_first_round', kick_attempts=-1)
            return 6
        if status != 0:
            emit('error', status=int(status))
            return 5
        if phase < 0:
            emit('first_round', kick_attempts=-1)
            warmup_rounds = closed
        else:
            emit('phase', phase=phase, seq=seq)
            windows.append(array.array('q', stamps[:closed].tolist()))
        seq += closed
    report_windows(windows, warmup_rounds, stale_total)
    return 0
