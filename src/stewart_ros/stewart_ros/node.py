"""How every node of the suite starts, spins and stops: one ``main()`` for all of them.

``ros2 run PKG EXE`` calls the executable's ``main()``; each node module's ``main`` is just
``return run_node(NodeClass, 'name', args)``. What it guarantees:

* ``-h`` / ``--help`` (outside ``--ros-args``) prints the node's parameters (name, type,
  default, unit, valid values, description: its :class:`~stewart_ros.params.Param` table) and
  exits 0 before ``rclpy.init``: no node, no topic, no file;
* a parameter given to the node (``-p``, ``--params-file``) that it does not declare is named
  in one warning: rclpy ignores it silently otherwise (:func:`warn_undeclared_overrides`);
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
  frozen out of the garbage collector before the spin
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
from typing import Callable, Sequence, Union

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from stewart_model.errors import StewartError

from .params import Param, help_text, warn_undeclared_overrides

__all__ = ['spin', 'run_node', 'log_to', 'executor_kind', 'freeze_startup_objects', 'EXECUTORS',
           'CONFIGURATION_ERRORS', 'EXIT_OK', 'EXIT_BAD_CONFIGURATION', 'HELP_FLAGS',
           'help_requested', 'print_help']

EXIT_OK = 0
EXIT_BAD_CONFIGURATION = 2
#: Exceptions a node constructor raises for a bad parameter or file: reported in one line.
CONFIGURATION_ERRORS = (StewartError, ParameterException, OSError, ValueError)
HELP_FLAGS = ('-h', '--help')
#: A node's parameter table, or a function that builds it (the controller's depends on the
#: default platform file, read only when help is asked for).
ParameterTable = Union[Sequence[Param], Callable[[], Sequence[Param]]]


def help_requested(args: Sequence[str] | None = None) -> bool:
    """Return whether the command line asks for help (``-h``/``--help`` outside ``--ros-args``).

    ``args`` as given to ``rclpy.init`` (``None``: ``sys.argv``). A ``--help`` inside
    ``--ros-args`` is rcl's own and is left to it.
    """
    argv = list(sys.argv if args is None else args)
    try:
        user = rclpy.utilities.remove_ros_args(argv)
    except Exception:  # noqa: BLE001 - rcl refuses the ROS arguments: rclpy.init reports it
        return False
    return any(a in HELP_FLAGS for a in user)


def print_help(name: str, parameters: ParameterTable, summary: str = '') -> None:
    """Print the usage and parameter table of node ``name`` to stdout."""
    table = parameters() if callable(parameters) else parameters
    print(help_text(name, table, summary), flush=True)


def _summary_of(factory: Callable[[], Node]) -> str:
    """First line of the module docstring of the node class (what the executable does)."""
    doc = getattr(sys.modules.get(getattr(factory, '__module__', '')), '__doc__', None) or ''
    return doc.strip().splitlines()[0] if doc.strip() else ''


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
    """Collect the young generations, then freeze every tracked object out of later collections.

    Frozen objects are never scanned again (``gc.freeze``), so no later collection pauses
    every thread of the process for the start-up heap (see the module docstring). They are
    still freed by reference counting. Returns how many objects were frozen.

    Only generations 0 and 1 are collected first: a full collection here found 7-17
    unreachable objects in a plant or controller node (of ~137k) and took 0.1 s of the
    start-up's CPU (docs/PERFORMANCE.md, fifteenth session); those few cycles stay frozen.
    """
    gc.collect(1)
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
             args: Sequence[str] | None = None,
             parameters: ParameterTable | None = None,
             preload: Callable[[], None] | None = None) -> int:
    """Construct the node with ``factory``, spin it, stop cleanly; return the exit code.

    With ``parameters`` (the node's table) and ``-h``/``--help`` on the command line, print
    them and return 0 without starting anything.

    ``preload`` runs once the node is constructed, before it spins: what its configure
    transition would load anyway (the plant's and the controller's compiled code). A managed
    node waiting for that transition is idle while discovery connects it with whoever drives
    it (a few tenths of a second, measured: docs/PERFORMANCE.md, fifteenth session); the load
    fills that wait instead of following it. DDS discovery runs on its own threads meanwhile;
    a service request that arrives is answered once the node spins.
    """
    from . import startup

    if parameters is not None and help_requested(args):
        print_help(name, parameters, _summary_of(factory))
        return EXIT_OK
    rclpy.init(args=None if args is None else list(args))
    startup.started()
    node = _construct(factory, name)
    if isinstance(node, int):
        return node
    from .lifecycle import ManagedNode

    if not isinstance(node, ManagedNode):   # a managed node warns once it is configured
        warn_undeclared_overrides(node)
    if preload is not None:
        try:
            preload()
        except (KeyboardInterrupt, ExternalShutdownException):
            node.destroy_node()
            rclpy.try_shutdown()
            return EXIT_OK
    freeze_startup_objects()    # after the preload: what it allocated is frozen too
    try:
        _spin_maybe_profiled(node, name)
    finally:
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001 - destroying after the context died; nothing to keep
            if node.context.ok():
                raise
        rclpy.try_shutdown()
    return EXIT_OK


def _construct(factory: Callable[[], Node], name: str) -> Node | int:
    """Return the node ``factory`` builds, or the exit code of a stop or a bad configuration.

    (The context is shut down when an exit code is returned.)
    """
    context = rclpy.get_default_context()
    try:
        return factory()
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


def _spin_maybe_profiled(node: Node, name: str) -> None:
    """:func:`spin`; under cProfile to ``$STEWART_PROFILE_DIR/NAME.prof`` when that is set.

    (A developer aid: the node's spin profiled, written at exit.)
    """
    profile_dir = os.environ.get('STEWART_PROFILE_DIR')
    if not profile_dir:
        spin(node)
        return
    import cProfile

    profiler = cProfile.Profile()
    try:
        profiler.runcall(spin, node)
    finally:
        os.makedirs(profile_dir, exist_ok=True)
        profiler.dump_stats(os.path.join(profile_dir, f'{name}.prof'))
