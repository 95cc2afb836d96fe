"""How every node of the suite starts, spins and stops: one ``main()`` for all of them.

``ros2 run PKG EXE`` calls the executable's ``main()``; each node module's ``main`` is just
``return run_node(NodeClass, 'name', args)``. What it guarantees:

* bad configuration (:class:`~stewart_model.errors.StewartError`, rclpy's parameter
  exceptions, a missing file) gives one line ``name: invalid configuration: ...`` on stderr
  and exit code 2, no traceback;
* SIGINT and SIGTERM (rclpy installs handlers for both) end the spin; the node is destroyed
  and the context shut down, and the process exits with 0 within a bounded time even when the
  signal arrives while a callback publishes (the publish then fails on the dying context,
  which is the expected end, not an error) or while the node is still being constructed (a
  constructor that fails because the context went down is a stop, not a fault; a half-built
  node's ``destroy_node`` still runs, so a recorder closes the bag it opened);
* the Jazzy idiom otherwise: ``rclpy.init()``, spin, ``destroy_node()``, ``try_shutdown()``;
* ``STEWART_PROFILE_DIR=DIR`` runs the spin under cProfile and writes ``DIR/<name>.prof``;
* what the constructor built (imports, numba dispatchers, the models: ~146k objects) is
  collected once and frozen out of the garbage collector before the spin
  (:func:`freeze_startup_objects`).

Why the freeze: CPython's full (generation 2) collection scans every tracked object while it
holds the GIL. In a node process that is 50-58 ms on a quiet machine here, and the first one
falls due within about a second of the spin (a node is constructed with generation 2 nearly
full); on two loaded CPUs it took over 0.1 s. A realtime stepping thread then waits for the GIL
that long: the restarted plant's LegState stream stopped for more than the controller's 0.1 s
(a fault test saw it in 3 of 10 runs under load, 0 of 5 since). After the freeze a full
collection scans only what was allocated since (microseconds for the steady state of a 1 kHz
loop).

Executor: rclpy 7.1's C++ ``rclpy.experimental.EventsExecutor`` by default (``events``): it
dispatches a callback in a fraction of the Python ``SingleThreadedExecutor``'s ~75 µs, which
takes lockstep over DDS from ~450 to ~750-950 steps per wall second here (docs/PERFORMANCE.md).
``STEWART_EXECUTOR=single`` selects the Python executor. The C++ executor's ``spin()``
dispatches nothing in rclpy 7.1 (bench/bench_ring.py found it: that is why an earlier attempt
"stalled"), but its ``spin_until_future_complete`` works, so :func:`spin` waits that way on a
future that the context's shutdown completes.
"""
from __future__ import annotations

import gc
import os
import sys
from typing import Callable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from stewart_model.errors import StewartError

__all__ = ['spin', 'run_node', 'log_to', 'executor_kind', 'freeze_startup_objects', 'EXECUTORS',
           'CONFIGURATION_ERRORS', 'EXIT_OK', 'EXIT_BAD_CONFIGURATION']

EXIT_OK = 0
EXIT_BAD_CONFIGURATION = 2
#: Exceptions a node constructor raises for a bad parameter or file: reported in one line.
CONFIGURATION_ERRORS = (StewartError, ParameterException, OSError, ValueError)


def log_to(logger: object, level: str, text: str) -> None:
    """Log ``text`` at ``level`` ('info' | 'warn' | 'error') — what the adapters report.

    One call site per severity: rclpy refuses a call site that changes severity.
    """
    if level == 'error':
        logger.error(text)          # type: ignore[attr-defined]
    elif level == 'warn':
        logger.warning(text)        # type: ignore[attr-defined]
    else:
        logger.info(text)           # type: ignore[attr-defined]


EXECUTORS = ('single', 'events')


def executor_kind() -> str:
    """Return the executor the nodes use (``STEWART_EXECUTOR``, default ``events``)."""
    kind = os.environ.get('STEWART_EXECUTOR', 'events')
    if kind not in EXECUTORS:
        raise ValueError(f'STEWART_EXECUTOR={kind!r}: valid: {", ".join(EXECUTORS)}')
    return kind


def freeze_startup_objects() -> int:
    """Collect what start-up left, then freeze the survivors out of later collections.

    Frozen objects are never scanned again (``gc.freeze``), so no later collection pauses
    every thread of the process for the start-up heap (see the module docstring). They are
    still freed by reference counting. Returns how many objects were frozen.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def spin(node: Node) -> None:
    """Spin ``node`` until shutdown, Ctrl-C or SIGTERM."""
    if executor_kind() == 'events':
        from rclpy.experimental import EventsExecutor
        from rclpy.task import Future

        executor = EventsExecutor(context=node.context)
        forever = Future()
        node.context.on_shutdown(lambda: forever.set_result(None))

        def run() -> None:
            while node.context.ok() and not forever.done():
                executor.spin_until_future_complete(forever, timeout_sec=3600.0)
    else:
        executor = SingleThreadedExecutor(context=node.context)
        run = executor.spin
    executor.add_node(node)
    try:
        run()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A callback that publishes while SIGINT/SIGTERM tears the context down fails with an
        # RCLError or an invalid-handle error: that is the end of the run, not a fault.
        if node.context.ok():
            raise
    finally:
        executor.shutdown(timeout_sec=1.0)


def run_node(factory: Callable[[], Node], name: str,
             args: Sequence[str] | None = None) -> int:
    """Construct the node with ``factory``, spin it, stop cleanly; return the exit code."""
    from . import startup

    rclpy.init(args=None if args is None else list(args))
    startup.started()
    context = rclpy.get_default_context()
    try:
        node = factory()
    except (KeyboardInterrupt, ExternalShutdownException):
        rclpy.try_shutdown()
        return EXIT_OK
    except Exception as err:
        if not context.ok():
            # SIGINT/SIGTERM during construction: rclpy shut the context down and the next
            # rcl call failed. That is a stop.
            rclpy.try_shutdown()
            return EXIT_OK
        if isinstance(err, CONFIGURATION_ERRORS):
            print(f'{name}: invalid configuration: {err}', file=sys.stderr, flush=True)
            rclpy.try_shutdown()
            return EXIT_BAD_CONFIGURATION
        raise
    freeze_startup_objects()
    profile_dir = os.environ.get('STEWART_PROFILE_DIR')
    try:
        if profile_dir:
            # Developer aid: the node's spin under cProfile, written at exit to DIR/NAME.prof.
            import cProfile

            profiler = cProfile.Profile()
            try:
                profiler.runcall(spin, node)
            finally:
                os.makedirs(profile_dir, exist_ok=True)
                profiler.dump_stats(os.path.join(profile_dir, f'{name}.prof'))
        else:
            spin(node)
    finally:
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001 - destroying after the context died; nothing to keep
            if node.context.ok():
                raise
        rclpy.try_shutdown()
    return EXIT_OK
