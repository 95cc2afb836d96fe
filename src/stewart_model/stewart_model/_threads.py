"""Threads over independent samples: a batch kernel run on contiguous chunks at once.

The compiled batch kernels (:func:`stewart_model._compiled.feedforward_batch`,
:func:`~stewart_model._compiled.plant_advance_batch`,
:func:`~stewart_model._compiled.plant_outputs_batch`) are ``njit(nogil=True)`` and take a
range ``[start, stop)`` of their samples (or plants): the samples of a batch are split into
contiguous chunks, one per thread, each chunk with its own workspace, so every sample's
arithmetic is that of the one-thread run, bit for bit, whatever the number of threads and
the chunk boundaries (a test). The calling thread runs the first chunk itself; the others
go to one module-level pool, created on first use and reused (starting threads per call
would cost more than a small batch).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Callable, List, Optional, Sequence, Tuple, Type, TypeVar

import numpy as np

__all__ = ['available_cpus', 'check_threads', 'thread_count', 'chunk_bounds', 'run_chunks']

T = TypeVar('T')

_POOL: Optional[ThreadPoolExecutor] = None
_POOL_WORKERS = 0
_LOCK = threading.Lock()


def available_cpus() -> int:
    """Return the number of CPUs this process may run on (its affinity mask)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:                           # not Linux
        return os.cpu_count() or 1


def check_threads(threads: object, name: str, error: Type[Exception]) -> Optional[int]:
    """Validate a ``threads`` argument: None, or an int >= 1 (not a bool).

    Parameters
    ----------
    threads : object
        The value given.
    name : str
        The argument's name in the message (e.g. ``'threads'``).
    error : type of Exception
        Raised for a bad value (the calling module's: ``InvalidInputError`` for a call's
        argument, ``ParameterError`` for a constructor's).

    Returns
    -------
    int or None
    """
    if threads is None:
        return None
    if (isinstance(threads, (bool, np.bool_)) or not isinstance(threads, (int, np.integer))
            or threads < 1):
        raise error(f'{name}: expected None (the CPUs this process may use) or an int >= 1, '
                    f'got {threads!r}.')
    return int(threads)


def thread_count(threads: Optional[int], n: int, min_items: int) -> int:
    """Return how many chunks (threads) to split ``n`` independent items into.

    ``threads`` None: :func:`available_cpus`, but 1 below ``min_items`` items (where the
    hand-over to the pool costs more than the threads save, measured). An int: that many,
    at most one per item.
    """
    if threads is None:
        threads = available_cpus() if n >= min_items else 1
    return max(1, min(threads, n))


def chunk_bounds(n: int, k: int) -> List[Tuple[int, int]]:
    """Split ``range(n)`` into ``k`` contiguous ``(start, stop)`` chunks of near-equal size."""
    return [(i * n // k, (i + 1) * n // k) for i in range(k)]


def _pool(workers: int) -> ThreadPoolExecutor:
    """Return the module's pool, with at least ``workers`` threads (created lazily)."""
    global _POOL, _POOL_WORKERS
    with _LOCK:
        if _POOL is None or _POOL_WORKERS < workers:
            old = _POOL
            _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix='stewart-batch')
            _POOL_WORKERS = workers
            if old is not None:
                old.shutdown(wait=False)             # its idle threads exit
        return _POOL


def _forget_pool() -> None:
    """After a fork the child has none of the parent's threads: start a new pool there."""
    global _POOL, _POOL_WORKERS, _LOCK
    _POOL, _POOL_WORKERS, _LOCK = None, 0, threading.Lock()


if hasattr(os, 'register_at_fork'):
    os.register_at_fork(after_in_child=_forget_pool)


def run_chunks(fn: Callable[[int, int, int], T], bounds: Sequence[Tuple[int, int]]
               ) -> List[T]:
    """Run ``fn(j, start, stop)`` for every chunk ``j``, at once; return the results in order.

    The first chunk runs in the calling thread, the others on the pool. Every chunk has
    finished when this returns (or raises: the first chunk's exception in chunk order).
    """
    if len(bounds) == 1:
        return [fn(0, *bounds[0])]
    pool = _pool(len(bounds) - 1)
    futures: List[Future[T]] = [pool.submit(fn, j, lo, hi)
                                  for j, (lo, hi) in enumerate(bounds[1:], 1)]
    try:
        first = fn(0, *bounds[0])
    finally:
        rest = [(f.exception(), f) for f in futures]     # waits for every chunk
    for exc, _ in rest:
        if exc is not None:
            raise exc
    return [first] + [f.result() for _, f in rest]
