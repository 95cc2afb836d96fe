"""Threads over independent samples: a batch kernel run on contiguous chunks at once.

The compiled batch kernels (:func:`stewart_model.kernels.feedforward_batch`,
:func:`~stewart_model.kernels.plant_advance_batch`,
:func:`~stewart_model.kernels.plant_outputs_batch`) are ``njit(nogil=True)`` and take a
range ``[start, stop)`` of their samples (or plants). :func:`plan` splits a batch into
contiguous chunks, a few per thread; :func:`run_chunks` runs them on ``workers`` threads at
once, each thread taking the next chunk not yet taken (so a thread that shares its CPU with
another process does fewer chunks and the others are not left waiting for it) and each with
its own workspace. Every sample's arithmetic is that of the one-thread run, bit for bit,
whatever the number of threads, the chunk boundaries and which thread ran which chunk (a
test). The calling thread is one of the workers; the others come from one module-level
pool, created on first use and reused (starting threads per call would cost more than a
small batch).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Callable, List, Optional, Sequence, Tuple, Type, TypeVar

import numpy as np

__all__ = ['available_cpus', 'check_threads', 'thread_count', 'chunk_bounds', 'plan',
           'run_chunks', 'CHUNKS_PER_THREAD']

T = TypeVar('T')

#: Chunks per thread of a large batch (:func:`plan`): enough that a thread slowed by another
#: process on its CPU leaves its share to the others, few enough that the per-chunk call
#: (a few us) stays small against the chunk.
CHUNKS_PER_THREAD = 8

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
    """Return how many threads to run ``n`` independent items on.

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


def plan(threads: Optional[int], n: int, min_items: int) -> Tuple[int, List[Tuple[int, int]]]:
    """Return the threads and the chunks to run ``n`` items on.

    The threads of :func:`thread_count`; one chunk per thread, and up to
    :data:`CHUNKS_PER_THREAD` per thread as long as a chunk keeps at least ``min_items // 2``
    items.
    """
    k = thread_count(threads, n, min_items)
    if k == 1:
        return 1, [(0, n)]
    chunks = max(k, min(CHUNKS_PER_THREAD * k, n // max(min_items // 2, 1)))
    return k, chunk_bounds(n, chunks)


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


def run_chunks(fn: Callable[[int, int, int], T], bounds: Sequence[Tuple[int, int]],
               workers: Optional[int] = None) -> List[T]:
    """Run ``fn(worker, start, stop)`` for every chunk on ``workers`` threads at once.

    Parameters
    ----------
    fn : callable
        Runs one chunk; ``worker`` (``0 .. workers - 1``) names the thread running it, so
        that ``fn`` can use that thread's workspace (a thread runs one chunk at a time).
    bounds : sequence of (int, int)
        The chunks ``(start, stop)``.
    workers : int, optional
        Threads (default: one per chunk), the calling thread among them.

    Returns
    -------
    list
        ``fn``'s results in the order of ``bounds``. Every chunk has finished (or was never
        started, after a chunk raised) when this returns or raises: the exception of the
        first chunk in ``bounds`` order that raised.
    """
    nb = len(bounds)
    k = min(nb if workers is None else workers, nb)
    if k <= 1:
        return [fn(0, lo, hi) for lo, hi in bounds]
    results: List[Optional[T]] = [None] * nb
    errors: List[Optional[BaseException]] = [None] * nb
    taken, failed = [0], [False]
    lock = threading.Lock()

    def work(worker: int) -> None:
        while True:
            with lock:
                i = taken[0]
                if i >= nb or failed[0]:
                    return
                taken[0] = i + 1
            try:
                results[i] = fn(worker, *bounds[i])
            except BaseException as exc:        # re-raised in the calling thread
                errors[i] = exc
                failed[0] = True

    pool = _pool(k - 1)
    futures: List[Future[None]] = [pool.submit(work, w) for w in range(1, k)]
    try:
        work(0)
    finally:
        for f in futures:
            f.result()                          # waits; work() itself never raises
    for exc in errors:
        if exc is not None:
            raise exc
    return results  # type: ignore[return-value]
