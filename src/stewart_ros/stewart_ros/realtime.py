"""Realtime scheduling of a node process, as ros2_control does for its control loop.

A realtime node's 1 kHz path is more than one thread: the DDS threads that receive a message,
the rclpy executor that runs its callback, and (the plant) the stepping thread. Under load a
normally scheduled thread of that path waits behind every CPU hog, so one FIFO thread is not
enough (measured, issue #25: 63 % of the plant's steps got a fresh command under two hogs with
only the plant's stepping thread on SCHED_FIFO). :func:`make_process_realtime` therefore puts
*every* thread of the process on ``SCHED_FIFO`` and locks its memory (``mlockall``: no page
fault on the path), where the OS permits (root or CAP_SYS_NICE / RLIMIT_RTPRIO here); where it
does not, one log line says so and the node runs with normal scheduling. Threads started later
inherit the policy (``pthread_create``'s default), so a thread that must run above the others
(the plant's stepping thread) raises itself with :func:`raise_thread_priority`. Linux's
realtime throttling (``sched_rt_runtime_us``, 95 % by default) keeps the machine responsive.

A realtime process also asks the kernel for a CPU wake-up latency of 0 us
(:func:`hold_cpu_latency`: ``/dev/cpu_dma_latency``, held while the file is open, as cyclictest
and realtime Linux setups do: the kernel's PM QoS limit on how deeply an idle CPU may sleep).
On this VM an idle vCPU woke late: quiet runs lost more fresh commands than runs under two CPU
hogs, whose CPUs never idle. Measured (#25, bench_realtime, quiet rounds, one afternoon): 6 of
12 rounds at 99.9 % fresh without, 8 of 9 with (the one miss the first run after a bootstrap).
Where the file cannot be opened (no root) the log line says so and nothing else changes.

Every policy set here carries ``SCHED_RESET_ON_FORK``: a process this one starts (a tool, a
test's node processes when a node was built in a test's own process) begins on normal
scheduling instead of inheriting SCHED_FIFO. Without it, one in-process realtime plant in the
test suite put every node process the suite started afterwards on SCHED_FIFO, and the two-core
machine starved (load 34, commands minutes late). :func:`make_process_normal` undoes
:func:`make_process_realtime` for a process that hosted a realtime node only for a while.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import struct
import sys
import threading
from typing import Callable

from .cpus import process_thread_ids

__all__ = ['make_process_realtime', 'make_process_normal', 'raise_thread_priority',
           'lock_memory', 'hold_cpu_latency', 'release_cpu_latency', 'CPU_LATENCY_DEVICE']

Log = Callable[[str, str], None]      # (level 'info' | 'warn', text)

_MCL_CURRENT, _MCL_FUTURE = 1, 2
_locked: bool | None = None           # once per process
#: The kernel's PM QoS interface: a process writes the largest CPU wake-up latency it accepts
#: (int32, us); the request holds while the file stays open.
CPU_LATENCY_DEVICE = '/dev/cpu_dma_latency'
_latency_fd: int | None = None        # this process's open request, once per process


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)


def _set_fifo(tid: int, priority: int) -> None:
    """SCHED_FIFO at ``priority`` for thread ``tid`` (0: the caller), not inherited on fork."""
    os.sched_setscheduler(tid, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK,
                          os.sched_param(priority))


def lock_memory() -> str:
    """Lock the process's memory (``mlockall(MCL_CURRENT | MCL_FUTURE)``); '' or why not."""
    global _locked
    if _locked:
        return ''
    try:
        if _libc().mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            return os.strerror(ctypes.get_errno())
    except (OSError, AttributeError) as err:
        return str(err)
    _locked = True
    return ''


def hold_cpu_latency(latency_us: int = 0) -> str:
    """Ask for CPU wake-ups within ``latency_us`` while this process lives; '' or why not.

    Idle CPUs then stay in (or poll from) shallow idle states instead of halting (module
    docstring). Held until :func:`release_cpu_latency` or the process's exit.
    """
    global _latency_fd
    if _latency_fd is not None:
        return ''
    try:
        fd = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY)
    except OSError as err:
        return f'{CPU_LATENCY_DEVICE}: {err.strerror}'
    try:
        os.write(fd, struct.pack('<i', int(latency_us)))
    except OSError as err:
        os.close(fd)
        return f'{CPU_LATENCY_DEVICE}: {err.strerror}'
    _latency_fd = fd
    return ''


def release_cpu_latency() -> None:
    """Withdraw :func:`hold_cpu_latency`'s request (close the file), if one is held."""
    global _latency_fd
    if _latency_fd is not None:
        try:
            os.close(_latency_fd)
        except OSError:
            pass
        _latency_fd = None


def raise_thread_priority(priority: int, rate_hz: float = 1000.0) -> str:
    """Put the calling thread on ``SCHED_FIFO`` at ``priority`` (1-99); '' or why not.

    Also shortens CPython's switch interval below one period of ``rate_hz``: a FIFO thread
    waiting for the GIL would otherwise wait up to 5 ms for another thread to let go of it.
    """
    try:
        _set_fifo(0, priority)
    except (PermissionError, OSError, AttributeError) as err:
        return str(err)
    sys.setswitchinterval(min(sys.getswitchinterval(), 0.1 / rate_hz))
    return ''


def make_process_realtime(priority: int, log: Log, what: str, rate_hz: float = 1000.0) -> bool:
    """Put every thread of this process on ``SCHED_FIFO`` at ``priority``, memory locked.

    Also holds the CPU wake-up latency at 0 us (:func:`hold_cpu_latency`).

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority (1-99); 0 does nothing (normal scheduling).
    log : callable
        ``log(level, text)``: one line says what was granted, or what was not and why.
    what : str
        The node, for the line (``'controller'``).
    rate_hz : float
        The loop's rate (the GIL switch interval is set below one period).

    Returns
    -------
    bool
        True when the threads run on SCHED_FIFO.
    """
    if priority <= 0:
        return False
    refused = raise_thread_priority(priority, rate_hz)
    threads = 1
    if not refused:
        for tid in _thread_ids():
            try:
                _set_fifo(tid, priority)
                threads += 1
            except OSError:
                pass        # a thread that ended meanwhile
    if refused:
        log('warn', f'{what}: realtime_priority {priority} not granted ({refused}); running '
            'with normal scheduling (a loaded machine then delays the 1 kHz path)')
        return False
    locked = lock_memory()
    latency = hold_cpu_latency(0)
    log('info', f'{what}: {threads} threads at SCHED_FIFO priority {priority}, '
        + ('memory locked (mlockall)' if not locked else
           f'memory not locked (mlockall: {locked})')
        + (', CPU wake-up latency held at 0 us' if not latency else
           f', CPU wake-up latency not held ({latency})'))
    return True


def make_process_normal() -> None:
    """Put every thread of this process back on normal scheduling and unlock its memory.

    For a process that hosted a realtime node for a while (a test building the plant node in
    its own process): what :func:`make_process_realtime` and :func:`raise_thread_priority`
    did is undone (the latency request withdrawn too), so the rest of the process's life, and
    what it starts, run as before.
    """
    global _locked
    release_cpu_latency()
    for tid in [0, *_thread_ids()]:
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass        # a thread that ended meanwhile
    if _locked:
        try:
            _libc().munlockall()
        except (OSError, AttributeError):
            pass
        _locked = False


def _thread_ids() -> list[int]:
    """Return the kernel ids of this process's other threads (Linux /proc)."""
    me = threading.get_native_id()
    return [t for t in process_thread_ids() if t != me]
