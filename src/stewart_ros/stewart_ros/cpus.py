"""Which CPUs a node's threads run on: the ``cpu_affinity`` parameter (as ``taskset -c``).

ros2_control's controller manager has the same parameter, for the same reason. A lockstep
loop is a chain: the plant steps while the controller waits for its LegState, the controller
computes while the plant waits for its command. Nothing of the two runs in parallel, but
every hand-over wakes a thread, and a thread woken on another CPU waits for that CPU. On this
machine (a 2-vCPU VM) waking an idle vCPU costs more than a plant step. A 2-process rclpy ring
ran 3600-4200 rounds/s on any CPU and 9600-14400 with both processes on one CPU
(docs/PERFORMANCE.md, twentieth session). The orchestrator therefore puts the plant and the
controller on one CPU and the trajectory and the recorder on the others
(:func:`stewart_sim.engines.scenario.build_run_spec`); a user running the nodes by hand sets
the parameter, or starts them under ``taskset``.

:func:`pin_process` puts every thread of the process on the CPUs, Fast DDS's included.
The managed nodes call it at activation: configure loads their compiled code, which the plant
and the controller then do at once on two CPUs (pinned at configure, the two loads took turns
on one: start-up 4.3 s against about 3). Threads started later (the hop thread, the stepping
thread) inherit the mask from the thread that starts them. An empty list
leaves the process where the OS put it. A CPU this process may not use is a logged rejection,
not an error: a launch file written for another machine still runs, just unpinned.
"""
from __future__ import annotations

import os
import threading
from typing import Callable, Sequence

from .params import Param

__all__ = ['CPU_AFFINITY_PARAM', 'pin_process', 'process_thread_ids', 'allowed_cpus']

Log = Callable[[str, str], None]      # (level 'info' | 'warn', text): stewart_ros.node.log_to

#: Every node's parameter (plant, controller, trajectory, recorder).
CPU_AFFINITY_PARAM = Param(
    'cpu_affinity', None, '1', "CPUs this node's threads may run on, as taskset -c (empty = "
    'any); a lockstep run of the orchestrator puts the plant and the controller on one CPU, '
    'the trajectory and the recorder on the others', low=0, high=4095, kind='int[]')


def allowed_cpus() -> list[int]:
    """Return the CPUs this process may run on, in order (all of them where unknown)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):          # no affinity on this OS
        return list(range(os.cpu_count() or 1))


def process_thread_ids() -> list[int]:
    """Return the kernel ids of every thread of this process (Linux /proc; else the caller's)."""
    try:
        return sorted(int(t) for t in os.listdir('/proc/self/task'))
    except OSError:
        return [threading.get_native_id()]


def pin_process(cpus: Sequence[int], log: Log, what: str) -> bool:
    """Put every thread of this process, and those it starts later, on ``cpus``.

    Returns whether it did. Nothing for an empty ``cpus``; a CPU this process may not use, or
    an OS without affinity, is logged as a warning and leaves the threads where they are.
    """
    wanted = sorted({int(c) for c in cpus})
    if not wanted:
        return False
    allowed = allowed_cpus()
    missing = [c for c in wanted if c not in allowed]
    if missing or not hasattr(os, 'sched_setaffinity'):
        reason = (f'CPU {", ".join(map(str, missing))} not available (this process may use '
                  f'{", ".join(map(str, allowed))})' if missing else 'no CPU affinity here')
        log('warn', f'{what}: cpu_affinity {wanted} refused: {reason}; its threads run on '
                       'any CPU')
        return False
    for tid in process_thread_ids():
        try:
            os.sched_setaffinity(tid, wanted)
        except ProcessLookupError:              # a thread that ended meanwhile
            continue
    log('info', f'{what}: threads on CPU {", ".join(map(str, wanted))} (cpu_affinity)')
    return True
