"""Serialized messages taken and published from compiled code, straight through rcl.

A lockstep hop is: wait for one message, take it, do the step, publish the answer. Through
rclpy each of those is a Python call (the executor's wake-up and dispatch, a ``bytes`` object
per take, a pybind11 call per publish). This module lets a numba function do the whole hop
with the GIL released, calling the same rcl functions rclpy calls:

* :class:`SerializedPort` holds, in memory this process owns, one rcl wait set for one
  subscription and a serialized-message buffer each way (the rcl structures are laid out in an
  ``int64`` array, :attr:`SerializedPort.words`, so compiled code reads the taken length).
* :func:`take` (wait and take one message), :func:`publish` and :func:`steady_ns` are numba
  functions: call them from a jitted loop with the port's :attr:`SerializedPort.addresses`,
  :attr:`SerializedPort.words` and buffers.

The endpoints stay rclpy's: the node, its publisher and its subscription are created with
rclpy as usual (the graph, the QoS and the type support are theirs). The subscription must be
on a node that **no executor spins**: an executor would take the same messages. The port only
borrows the rcl handles, so the rclpy objects must outlive it.

A port may also wait on a guard condition (``guard``): triggering it from another thread
(``GuardCondition.trigger()``) wakes a compiled loop waiting in :func:`take`, which then returns
0 as on a timeout. That is how the executor's callbacks ask a node's loop for its lock.

Incoming messages are taken into rcutils' own buffer (rmw grows it when a message is larger)
and copied into :attr:`SerializedPort.inbox`; one larger than the inbox is refused
(``-RET_TOO_LARGE``), never truncated or written past it. rcl's signatures are in
``rcl/wait.h``, ``rcl/subscription.h`` and ``rcl/publisher.h``; pointers travel as ``intp``
(the same register on every ABI rcl runs on; user-space addresses are below 2**63). Importing
this module imports rclpy and numba; the functions are cached by numba like the kernels (rcl's
symbols are made global at import, before any cached code is loaded). Measured use:
``bench/bench_ring.py --executor compiled`` (docs/PERFORMANCE.md).
"""
from __future__ import annotations

import ctypes
from typing import Any

import numpy as np
from numba import njit, types

__all__ = ['SerializedPort', 'take', 'publish', 'steady_ns', 'RET_OK', 'RET_TIMEOUT',
           'RET_TAKE_FAILED', 'RET_TOO_LARGE']

RET_OK = 0                 # RCL_RET_OK
RET_TIMEOUT = 2            # RCL_RET_TIMEOUT: nothing arrived within the timeout
RET_TAKE_FAILED = 401      # RCL_RET_SUBSCRIPTION_TAKE_FAILED: woken, but nothing to take
RET_TOO_LARGE = 1_000_001  # ours, not rcl's: the message taken was larger than the inbox

# Words of SerializedPort.words: two rcutils_uint8_array_t (buffer, buffer_length,
# buffer_capacity, then the 5-pointer rcutils_allocator_t), then the rcl_wait_set_t
# (6 pointer/size pairs and the impl pointer).
_ARRAY_WORDS = 8
_IN, _OUT, _WAIT_SET = 0, _ARRAY_WORDS, 2 * _ARRAY_WORDS
_WAIT_SET_WORDS = 13
_LENGTH = 1                # buffer_length within an array
# SerializedPort.addresses: the rcl objects a compiled hop needs, in this order (GUARD: 0
# when the port has no guard condition).
WAIT_SET, SUBSCRIPTION, PUBLISHER, IN_MESSAGE, OUT_MESSAGE, INBOX, CAPACITY, GUARD = range(8)


class _Allocator(ctypes.Structure):
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _Libraries:
    """rcl and rcutils as this process loaded them (through rclpy), their symbols for numba."""

    def __init__(self) -> None:
        import rclpy  # noqa: F401  (loads librcl and librcutils the way the node does)

        # Opened again with RTLD_GLOBAL: the libraries rclpy loaded join the process's global
        # symbols, where LLVM resolves the compiled functions' calls to rcl_wait and the rest
        # by name (as numba's documentation of ExternalFunction describes), also when numba
        # loads them from its cache in another process.
        self.rcl = ctypes.CDLL('librcl.so', mode=ctypes.RTLD_GLOBAL)
        self.rcutils = ctypes.CDLL('librcutils.so', mode=ctypes.RTLD_GLOBAL)
        self.rcutils.rcutils_get_default_allocator.restype = _Allocator
        self.rcl.rcl_wait_set_init.argtypes = ([ctypes.c_void_p] + [ctypes.c_size_t] * 6
                                               + [ctypes.c_void_p, _Allocator])
        self.rcl.rcl_wait_set_fini.argtypes = [ctypes.c_void_p]
        self.rcutils.rcutils_uint8_array_init.argtypes = [ctypes.c_void_p, ctypes.c_size_t,
                                                          ctypes.c_void_p]
        self.rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.c_void_p]


_LIBS: _Libraries | None = None


def _libraries() -> _Libraries:
    global _LIBS
    if _LIBS is None:
        _LIBS = _Libraries()
    return _LIBS


class SerializedPort:
    """One subscription's messages taken, and one publisher's published, by compiled code.

    Parameters
    ----------
    context, subscription, publisher
        rclpy's ``Context``, ``Subscription`` and ``Publisher`` (their rcl handles are used;
        the subscription's node must not be spun by an executor).
    capacity_bytes : int
        Size of each buffer [bytes]; a larger incoming message is refused, not truncated.
    guard : rclpy.guard_condition.GuardCondition, optional
        Also waited on: its trigger wakes :func:`take` (which returns 0). Created with no
        node (``GuardCondition(None, None, context)``), so no executor waits on it too.
    """

    def __init__(self, context: Any, subscription: Any, publisher: Any,
                 capacity_bytes: int = 1 << 16, guard: Any = None) -> None:
        libs = _libraries()
        self._keep = (context, subscription, publisher, guard)
        self.inbox = np.zeros(capacity_bytes, np.uint8)    #: the last message taken (CDR)
        self.outbox = np.zeros(capacity_bytes, np.uint8)   #: what publish() sends (CDR)
        self.words = np.zeros(2 * _ARRAY_WORDS + _WAIT_SET_WORDS, np.int64)
        base = self.words.ctypes.data
        allocator = libs.rcutils.rcutils_get_default_allocator()
        # The incoming side: an rcutils array of its own (rmw may grow it), copied out.
        ret = libs.rcutils.rcutils_uint8_array_init(base + 8 * _IN, capacity_bytes,
                                                    ctypes.byref(allocator))
        if ret != RET_OK:
            raise RuntimeError(f'rcutils_uint8_array_init failed (return code {ret})')
        # The outgoing side: the outbox itself (publishing never grows it).
        self.words[_OUT] = self.outbox.ctypes.data
        self.words[_OUT + 2] = capacity_bytes
        self.words[_OUT + 3:_OUT + 8] = list((ctypes.c_int64 * 5).from_buffer_copy(allocator))
        ret = libs.rcl.rcl_wait_set_init(base + 8 * _WAIT_SET, 1, int(guard is not None),
                                         0, 0, 0, 0,
                                         context.handle.pointer,
                                         libs.rcutils.rcutils_get_default_allocator())
        if ret != RET_OK:
            libs.rcutils.rcutils_uint8_array_fini(base + 8 * _IN)
            raise RuntimeError(f'rcl_wait_set_init failed (rcl return code {ret})')
        self._open = True
        #: What the compiled functions need, indexed by WAIT_SET ... CAPACITY (rcl objects,
        #: the inbox and its size [bytes]).
        self.addresses = np.array([base + 8 * _WAIT_SET, subscription.handle.pointer,
                                   publisher.handle.pointer, base + 8 * _IN,
                                   base + 8 * _OUT, self.inbox.ctypes.data, capacity_bytes,
                                   guard.handle.pointer if guard is not None else 0],
                                  np.int64)

    def taken(self) -> bytes:
        """Return the whole message last taken, also one :func:`take` refused as too large.

        rcl took it into rcutils' buffer, which rmw grows to the message's size.
        """
        length = int(self.words[_IN + _LENGTH])
        return ctypes.string_at(int(self.words[_IN]), length) if length else b''

    def close(self) -> None:
        """Release the wait set and the incoming buffer (the rclpy endpoints are the caller's)."""
        if self._open:
            self._open = False
            libs = _libraries()
            libs.rcl.rcl_wait_set_fini(int(self.addresses[WAIT_SET]))
            libs.rcutils.rcutils_uint8_array_fini(int(self.addresses[IN_MESSAGE]))

    def __enter__(self) -> 'SerializedPort':
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


# The C functions the compiled code calls, by their names in the process's global symbols
# (typed Any: numba's types are not callables to a type checker).
_libraries()
_PTR = types.intp
_clear: Any = types.ExternalFunction('rcl_wait_set_clear', types.int32(_PTR))
_add: Any = types.ExternalFunction('rcl_wait_set_add_subscription',
                                   types.int32(_PTR, _PTR, _PTR))
_add_guard: Any = types.ExternalFunction('rcl_wait_set_add_guard_condition',
                                         types.int32(_PTR, _PTR, _PTR))
_wait: Any = types.ExternalFunction('rcl_wait', types.int32(_PTR, types.int64))
_take: Any = types.ExternalFunction('rcl_take_serialized_message',
                                    types.int32(_PTR, _PTR, _PTR, _PTR))
_publish: Any = types.ExternalFunction('rcl_publish_serialized_message',
                                       types.int32(_PTR, _PTR, _PTR))
_now: Any = types.ExternalFunction('rcutils_steady_time_now', types.int32(_PTR))
_reset_error: Any = types.ExternalFunction('rcutils_reset_error', types.void())
_copy: Any = types.ExternalFunction('memcpy', _PTR(_PTR, _PTR, _PTR))   # libc's


@njit(nogil=True, cache=True)
def take(addresses: np.ndarray, words: np.ndarray, timeout_ns: int) -> int:
    """Wait up to ``timeout_ns`` for a message and take it into the inbox.

    ``addresses`` and ``words`` are the port's. Returns the message's length [bytes] (> 0),
    0 if none came in time, or ``-code`` for an rcl error (``-RET_TOO_LARGE``: it did not fit
    the inbox, which keeps its old bytes). A trigger of the port's guard condition ends the
    wait too (0, when no message came with it).
    """
    ws = addresses[WAIT_SET]
    ret = _clear(ws)
    if ret == RET_OK:
        ret = _add(ws, addresses[SUBSCRIPTION], 0)
    if ret == RET_OK and addresses[GUARD] != 0:
        ret = _add_guard(ws, addresses[GUARD], 0)
    if ret == RET_OK:
        ret = _wait(ws, timeout_ns)
    if ret == RET_TIMEOUT:
        return 0
    if ret == RET_OK:
        # Woken by the guard alone, the take finds nothing (RET_TAKE_FAILED): 0 below.
        ret = _take(addresses[SUBSCRIPTION], addresses[IN_MESSAGE], 0, 0)
    if ret == RET_TAKE_FAILED:
        return 0
    if ret != RET_OK:
        _reset_error()                        # the error rcl recorded, cleared as rclpy does
        return -ret
    length = words[_IN + _LENGTH]
    if length > addresses[CAPACITY]:
        return -RET_TOO_LARGE
    _copy(addresses[INBOX], words[_IN], length)
    return length


@njit(nogil=True, cache=True)
def publish(addresses: np.ndarray, words: np.ndarray, length: int) -> int:
    """Publish the outbox's first ``length`` bytes; return rcl's code (0: sent)."""
    words[_OUT + _LENGTH] = length
    ret = _publish(addresses[PUBLISHER], addresses[OUT_MESSAGE], 0)
    if ret != RET_OK:
        _reset_error()
    return ret


@njit(nogil=True, cache=True)
def steady_ns(scratch: np.ndarray) -> int:
    """Return rcutils' steady clock [ns] (``scratch``: an int64 array of one element)."""
    _now(scratch.ctypes.data)
    return scratch[0]
