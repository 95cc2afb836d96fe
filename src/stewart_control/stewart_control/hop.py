"""The lockstep controller's plain step compiled end to end: LegState bytes in, currents out.

The lockstep node hands each LegState to :meth:`~.controller_io.ControllerIO.on_lockstep_legs`,
which decodes it, steps the core and encodes the outputs: ~100 us of Python around a ~6 us
compiled law. Most steps are *plain*, though: the LegState of the step after the last one,
its demand already there, nothing refused, no event, no change of the saturated legs, so
that the only output is the ``ActuatorCurrents``. :func:`controller_hop` does such a step
with no Python: it decodes the LegState at the fixed offsets of
:func:`stewart_ros.wire.leg_state_template`, steps the law (:func:`~.controller.
compiled_step`) on the step's demand from a :class:`DemandRing`, and encodes the currents at
the offsets of :func:`stewart_ros.wire.currents_template`. Every other step it **refuses**
(a negative ``HOP_*`` code), leaving the controller's records as they were, and the adapter
steps it as it always does. The rule is that of the in-process engine's block path
(``stewart_sim.engines.block``): a step is hopped only when the adapter would do nothing but
what :meth:`~.controller_io.ControllerIO.after_hop` reproduces, so the messages are the
reference path's byte for byte (``test/control/test_controller_hop.py``).

Use (the node, on its lockstep loop)::

    hop = ControllerHop(io)                     # once; hop.refresh() after reconfigure
    out = hop.on_demand(data)                   # instead of io.on_lockstep_demand(data)
    out = hop.take(data)                        # a LegState: the outputs, hopped ...
    if out is None:
        out = io.on_lockstep_legs(data)         # ... or refused: the reference path

A compiled caller calls :func:`controller_hop` itself with :attr:`ControllerHop.args`, the
step ``io.last_step + 1`` and ``io.saturated_any``, when :attr:`~.controller_io.
ControllerIO.hop_ready`, and then calls ``io.after_hop(stamp_ns, step)`` (which returns the
step's other outputs) before the next step.
"""
from __future__ import annotations

from typing import Any, NamedTuple, Optional

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stewart_ros import wire
from stewart_ros.names import WORLD_FRAME
from stewart_ros.topics import MAX_STAMP_NS, TOPIC_CURRENTS, TOPIC_POSE_ESTIMATE

from .config import FEEDFORWARD_MODELS
from .controller import Kernel, compiled_step
from .controller_io import DEMAND_BOUNDS, LEGS_BOUNDS, ControllerIO, Outputs

__all__ = ['DemandSlots', 'DemandRing', 'LegStateWire', 'CurrentsWire', 'HopConfig',
           'HopScratch', 'HopArgs', 'ControllerHop', 'controller_hop', 'run_hop',
           'HOP_NOT_READY', 'HOP_LAYOUT', 'HOP_STAMP', 'HOP_READINGS', 'HOP_NO_DEMAND',
           'HOP_DEMAND', 'HOP_EVENT', 'HOP_SATURATION', 'HOP_STALE', 'HOP_OUTBOX',
           'DEMAND_CAPACITY', 'OUTBOX_BYTES']

Array = NDArray[np.float64]
Bytes = NDArray[np.uint8]

#: Why a step was refused (:func:`controller_hop`'s negative return values). In every case
#: the controller's records are as they were before the call: the adapter steps it.
#:
#: * ``HOP_NOT_READY`` -- the adapter is not in the state a hop continues
#:   (:attr:`ControllerIO.hop_ready` false; :meth:`ControllerHop.hop` only);
#: * ``HOP_LAYOUT`` -- not the expected LegState: shorter than the template (or ``length``
#:   beyond the buffer), another encapsulation header or another frame_id;
#: * ``HOP_STAMP`` -- not stamped ``step * dt_ns`` exactly (a repeat, a step skipped, a
#:   stamp off the grid or back in time), or beyond ``MAX_STAMP_NS``;
#: * ``HOP_READINGS`` -- a reading not finite or beyond ``LEGS_BOUNDS``;
#: * ``HOP_NO_DEMAND`` -- the step's demand is not in the store (or was rewritten meanwhile);
#: * ``HOP_DEMAND`` -- its demand is not finite or is beyond ``DEMAND_BOUNDS``;
#: * ``HOP_EVENT`` -- the law reported an event (episode start or end, an error bit);
#: * ``HOP_SATURATION`` -- the saturated legs changed (the adapter publishes a status);
#: * ``HOP_STALE`` -- these arguments were replaced (:meth:`ControllerHop.refresh`) or their
#:   kernel and currents template disagree on the feedforward model;
#: * ``HOP_OUTBOX`` -- the outbox is shorter than the ActuatorCurrents.
HOP_NOT_READY, HOP_LAYOUT, HOP_STAMP, HOP_READINGS, HOP_NO_DEMAND, HOP_DEMAND, HOP_EVENT, \
    HOP_SATURATION, HOP_STALE, HOP_OUTBOX = range(-1, -11, -1)

#: Demand slots of a :class:`DemandRing` (steps): far more than the trajectory's look-ahead.
DEMAND_CAPACITY = 4096
#: Bytes of :attr:`ControllerHop.outbox`: the ActuatorCurrents of the longest model name.
OUTBOX_BYTES = max(wire.currents_template(m).data.size for m in FEEDFORWARD_MODELS)
_READINGS_BYTES = 18 * 8               # LegState: length, velocity, force, 6 float64 each
_NS = 1_000_000_000


# ---------------------------------------------------------------------------------------------
# The demand store
# ---------------------------------------------------------------------------------------------
class DemandSlots(NamedTuple):
    """The demands by step, slot ``step % capacity`` (what :func:`controller_hop` reads)."""

    step: NDArray[np.int64]     #: (capacity,) the step the slot holds; -1 none (or being written)
    motion: Array               #: (capacity, 3, 6) pose [m, rad], twist [m/s, rad/s],
    #:                             accel [m/s^2, rad/s^2], as wire.decode_motion gave them
    plain: Bytes                #: (capacity,) 1: finite and within DEMAND_BOUNDS


class DemandRing:
    """The demands the adapter stored, by step, for the compiled hop (filled from Python).

    Parameters
    ----------
    dt_ns : int
        The control step [ns]: a demand stamped ``k * dt_ns`` is the demand of step ``k``.
    capacity : int
        Slots; a step's slot is reused ``capacity`` steps later.

    Notes
    -----
    :meth:`put` marks the slot empty before writing it and sets its step last, and the hop
    checks the step again after the law, so a hop that races a ``put`` of its own slot
    refuses (``HOP_NO_DEMAND``) instead of using half a demand. Calling both from one thread
    (or under one lock) is simpler still.
    """

    def __init__(self, dt_ns: int, capacity: int = DEMAND_CAPACITY) -> None:
        self.dt_ns = int(dt_ns)
        self.slots = DemandSlots(np.full(capacity, -1, dtype=np.int64),
                                 np.zeros((capacity, 3, 6)), np.zeros(capacity, dtype=np.uint8))

    def put(self, motion: wire.Motion) -> bool:
        """Store a decoded demand (``wire.decode_motion``'s) as the demand of its step.

        Returns False, storing nothing, when the stamp is not a whole step (the adapter then
        steps the LegState of that stamp: it is not one the hop expects either).
        """
        step, rest = divmod(int(motion.stamp_ns), self.dt_ns)
        if rest or step < 0:
            return False
        s = self.slots
        slot = step % s.step.size
        s.step[slot] = -1                      # a hop racing this write refuses the slot
        values = s.motion[slot]
        values[0], values[1], values[2] = motion.pose, motion.twist, motion.accel
        # As stewart_sim's block path judges a demand plain (NaN compares False).
        s.plain[slot] = all(bool(np.all(np.abs(values[i]) <= bound))
                            for i, bound in enumerate(DEMAND_BOUNDS))
        s.step[slot] = step
        return True

    def clear(self) -> None:
        """Forget every demand."""
        self.slots.step[:] = -1


# ---------------------------------------------------------------------------------------------
# The hop's arguments, by name
# ---------------------------------------------------------------------------------------------
class LegStateWire(NamedTuple):
    """The LegState the hop accepts (:func:`stewart_ros.wire.leg_state_template`)."""

    template: Bytes         #: the whole message, stamp and readings zero
    sec_at: int             #: byte offsets of the stamp's int32 sec, uint32 nanosec
    nanosec_at: int
    readings_at: int        #: the 18 float64: length [m], velocity [m/s], force [N]
    frame_at: int           #: the frame_id string (length word included) and its size
    frame_size: int


class CurrentsWire(NamedTuple):
    """The ActuatorCurrents the hop writes (:func:`stewart_ros.wire.currents_template`)."""

    template: Bytes         #: the whole message of the model (padding included), fields zero
    sec_at: int             #: byte offsets: stamp's int32 sec, uint32 nanosec, uint64 step,
    nanosec_at: int
    step_at: int
    currents_at: int        #: total, feedforward, feedback [A] (18 float64),
    saturated_at: int       #: the 6 saturated flags (bytes 0/1),
    demanded_at: int        #: demanded length [m], velocity [m/s], force [N] (18 float64)
    model_code: int         #: the model's index in FEEDFORWARD_MODELS (the CONFIG record's)


class HopConfig(NamedTuple):
    """Step numbering and the plain step's bounds."""

    dt_ns: int              #: control step [ns]
    monitor_every: int      #: the estimate's condition is computed on these steps ...
    estimate_recorded: bool     #: ... if /controller/pose_estimate is built (not skipped)
    max_stamp_ns: int       #: stamps beyond go to the adapter (it refuses them)
    legs_bounds: Array      #: (3,) LEGS_BOUNDS: length [m], velocity [m/s], force [N]


class HopScratch(NamedTuple):
    """Work arrays and the controller's records as bytes (saved before the law, restored)."""

    readings: Array         #: (18,) the decoded readings ...
    readings_bytes: Bytes   #: ... and their bytes (the same memory: aligned floats)
    fields: Array           #: (18,) floats on their way into the outbox ...
    fields_bytes: Bytes     #: ... and their bytes
    state_bytes: Bytes      #: the Kernel's state record as bytes, and a copy saved
    saved_state: Bytes
    output_bytes: Bytes     #: the Kernel's output record as bytes, and a copy saved
    saved_output: Bytes
    current: Bytes          #: (1,) 1 while these arguments are the ControllerHop's own


class HopArgs(NamedTuple):
    """Everything :func:`controller_hop` needs besides the message and the step."""

    demands: DemandSlots
    legs: LegStateWire
    currents: CurrentsWire
    config: HopConfig
    ctrl: Kernel
    scratch: HopScratch


# ---------------------------------------------------------------------------------------------
# The compiled hop, in phases
# ---------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True, error_model='numpy')
def _u32(data: Bytes, at: int) -> int:
    """Read the little-endian uint32 at byte ``at``."""
    value = 0
    for i in range(4):
        value |= int(data[at + i]) << (8 * i)
    return value


@njit(cache=True, nogil=True, error_model='numpy')
def _put_int(data: Bytes, at: int, value: int, size: int) -> None:
    """Write ``value`` (>= 0) little endian into ``size`` bytes from ``at``."""
    for i in range(size):
        data[at + i] = (value >> (8 * i)) & 0xFF


@njit(cache=True, nogil=True, error_model='numpy')
def _same(data: Bytes, template: Bytes, start: int, size: int) -> bool:
    for i in range(start, start + size):
        if data[i] != template[i]:
            return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def _decode_legs(inbox: Bytes, length: int, stamp_ns: int, legs: LegStateWire, cfg: HopConfig,
                 sc: HopScratch) -> int:
    """Decode the LegState into ``sc.readings``; 0, or why it is not a plain one of ``stamp_ns``.

    What ``wire.decode_leg_state`` reads, for the one layout of the template: a message
    whose header and frame_id are the template's has its stamp and readings at its offsets.
    """
    t = legs.template
    if length < t.size or length > inbox.size:
        return HOP_LAYOUT
    if not (_same(inbox, t, 0, 4) and _same(inbox, t, legs.frame_at, legs.frame_size)):
        return HOP_LAYOUT
    sec = _u32(inbox, legs.sec_at)
    if sec >= 1 << 31:
        sec -= 1 << 32                     # int32
    if sec * _NS + _u32(inbox, legs.nanosec_at) != stamp_ns:
        return HOP_STAMP
    for i in range(_READINGS_BYTES):
        sc.readings_bytes[i] = inbox[legs.readings_at + i]
    for r in range(3):       # as the adapter screens them; NaN fails the comparison
        for j in range(6):
            if not abs(sc.readings[6 * r + j]) <= cfg.legs_bounds[r]:
                return HOP_READINGS
    return 0


@njit(cache=True, nogil=True, error_model='numpy')
def _demand_slot(step: int, demands: DemandSlots) -> int:
    """Return the slot of ``step``'s demand, or why there is no plain one (a negative code)."""
    slot = step % demands.step.size
    if demands.step[slot] != step:
        return HOP_NO_DEMAND
    if demands.plain[slot] == 0:
        return HOP_DEMAND
    return slot


@njit(cache=True, nogil=True, error_model='numpy')
def _step_law(step: int, stamp_ns: int, slot: int, saturated_before: bool,
              args: HopArgs) -> int:
    """Step the law as the adapter would; 0, or why not plain (the records then restored).

    The adapter steps the core at ``core_ns * 1e-9`` (``ControllerIO._step``) with the
    estimate's condition on monitor steps; an event or a change of the saturated legs
    makes the adapter publish a status, so those steps are its own: it recomputes them from
    the restored records, as the block path relies on.
    """
    ctrl, sc, cfg = args.ctrl, args.scratch, args.config
    sc.saved_state[:] = sc.state_bytes
    sc.saved_output[:] = sc.output_bytes
    m = args.demands.motion[slot]
    monitor = step % cfg.monitor_every == 0 and cfg.estimate_recorded
    ev = compiled_step(stamp_ns * 1e-9, m[0], m[1], m[2], sc.readings[0:6], sc.readings[6:12],
                       True, True, monitor, ctrl.legs, ctrl.constants, ctrl.config, ctrl.state,
                       ctrl.output, ctrl.scratch)
    saturated = False
    for j in range(6):
        saturated = saturated or ctrl.output[0].saturated[j] != 0
    why = 0
    if ev != 0:
        why = HOP_EVENT
    elif saturated != saturated_before:
        why = HOP_SATURATION
    elif args.demands.step[slot] != step:      # rewritten (DemandRing.put) while stepping
        why = HOP_NO_DEMAND
    if why != 0:
        sc.state_bytes[:] = sc.saved_state
        sc.output_bytes[:] = sc.saved_output
    return why


@njit(cache=True, nogil=True, error_model='numpy')
def _put_floats(outbox: Bytes, at: int, a: Array, b: Array, c: Array, sc: HopScratch) -> None:
    """Write three (6,) float arrays as 18 little-endian float64 from byte ``at``.

    Through the aligned scratch: the fields are at 4 mod 8 in the message (CDR aligns to the
    payload after the 4-byte header), not to be read as misaligned float64.
    """
    for j in range(6):
        sc.fields[j], sc.fields[6 + j], sc.fields[12 + j] = a[j], b[j], c[j]
    for i in range(_READINGS_BYTES):
        outbox[at + i] = sc.fields_bytes[i]


@njit(cache=True, nogil=True, error_model='numpy')
def _encode_currents(step: int, stamp_ns: int, args: HopArgs, outbox: Bytes) -> int:
    """Write step ``step``'s ActuatorCurrents into ``outbox``; its length [bytes].

    The fields ``ControllerIO._outputs`` encodes, from the output record (block.py's
    ``_keep`` reads the same).
    """
    cw, o = args.currents, args.ctrl.output[0]
    t = cw.template
    outbox[:t.size] = t
    _put_int(outbox, cw.sec_at, stamp_ns // _NS, 4)       # stamp >= 0: sec fits an int32
    _put_int(outbox, cw.nanosec_at, stamp_ns % _NS, 4)
    _put_int(outbox, cw.step_at, step, 8)
    _put_floats(outbox, cw.currents_at, o.total_a, o.feedforward_a, o.feedback_a, args.scratch)
    for j in range(6):
        outbox[cw.saturated_at + j] = 1 if o.saturated[j] != 0 else 0
    _put_floats(outbox, cw.demanded_at, o.demanded_length_m, o.demanded_velocity_m_s,
                o.demanded_force_n, args.scratch)
    return t.size


@njit(cache=True, nogil=True, error_model='numpy')
def controller_hop(inbox: Bytes, length: int, step: int, saturated_before: bool,
                   args: HopArgs, outbox: Bytes) -> int:
    """One plain lockstep step, LegState bytes to ActuatorCurrents bytes, or a refusal.

    Parameters
    ----------
    inbox : uint8 array
        The taken LegState's CDR bytes in ``inbox[:length]``.
    length : int
        Its size [bytes].
    step : int
        The step expected next: the adapter's ``last_step + 1``; the LegState must be
        stamped ``step * dt_ns`` [ns] exactly.
    saturated_before : bool
        A leg was saturated in the last step (``ControllerIO.saturated_any``).
    args : HopArgs
        :attr:`ControllerHop.args`.
    outbox : uint8 array
        Where the ActuatorCurrents go (at least :data:`OUTBOX_BYTES`).

    Returns
    -------
    int
        The ActuatorCurrents' length in ``outbox`` (> 0): the step is done, the adapter is to
        be told (``ControllerIO.after_hop``); or a negative ``HOP_*`` code: refused, nothing
        changed, the adapter steps the same bytes (``on_lockstep_legs``).
    """
    if args.scratch.current[0] == 0 or args.ctrl.config[0].feedforward_model != \
            args.currents.model_code:
        return HOP_STALE
    if outbox.size < args.currents.template.size:
        return HOP_OUTBOX
    cfg = args.config
    if step < 0 or step > cfg.max_stamp_ns // cfg.dt_ns:
        return HOP_STAMP
    stamp_ns = step * cfg.dt_ns
    why = _decode_legs(inbox, length, stamp_ns, args.legs, cfg, args.scratch)
    if why != 0:
        return why
    slot = _demand_slot(step, args.demands)
    if slot < 0:
        return slot
    why = _step_law(step, stamp_ns, slot, saturated_before, args)
    if why != 0:
        return why
    return _encode_currents(step, stamp_ns, args, outbox)


# Called through an Any: mypy types a numba dispatcher's call without its parameters.
_controller_hop: Any = controller_hop


def run_hop(inbox: Bytes, length: int, step: int, saturated_before: bool, args: HopArgs,
            outbox: Bytes) -> int:
    """:func:`controller_hop` from Python (typed); its return value as an int."""
    return int(_controller_hop(inbox, length, step, saturated_before, args, outbox))


# ---------------------------------------------------------------------------------------------
# The arguments of one adapter, and the Python face
# ---------------------------------------------------------------------------------------------
def legs_wire(frame_id: str = WORLD_FRAME) -> LegStateWire:
    """Return the :class:`LegStateWire` of LegStates in ``frame_id``."""
    t = wire.leg_state_template(frame_id)
    (frame_at, frame_size), = t.strings
    return LegStateWire(t.data, t.marks[0], t.marks[1], t.marks[2], frame_at, frame_size)


def currents_wire(feedforward_model: str, frame_id: str = WORLD_FRAME) -> CurrentsWire:
    """Return the :class:`CurrentsWire` of ``feedforward_model``'s ActuatorCurrents."""
    t = wire.currents_template(feedforward_model, frame_id)
    sec, nsec, step, currents, saturated, demanded = t.marks
    return CurrentsWire(t.data, sec, nsec, step, currents, saturated, demanded,
                        FEEDFORWARD_MODELS.index(feedforward_model))


def _scratch(ctrl: Kernel) -> HopScratch:
    readings, fields = np.zeros(18), np.zeros(18)
    state, output = ctrl.state.view(np.uint8), ctrl.output.view(np.uint8)
    return HopScratch(readings, readings.view(np.uint8), fields, fields.view(np.uint8), state,
                      np.empty_like(state), output, np.empty_like(output),
                      np.ones(1, dtype=np.uint8))


class ControllerHop:
    """The compiled hop of one :class:`ControllerIO` (its arguments kept current).

    Parameters
    ----------
    io : ControllerIO
        The lockstep adapter; its ``skip`` set already.
    capacity : int
        Slots of the :class:`DemandRing` [steps].
    frame_id : str
        The frame of the LegStates and ActuatorCurrents (the suite's world frame).

    Notes
    -----
    The arguments hold the core's :attr:`~.controller.Controller.kernel`, which
    ``Controller.reconfigure`` replaces (a new configuration record), and the currents
    template of its feedforward model: call :meth:`refresh` after every parameter change.
    It marks the arguments it replaces stale, so a compiled loop still holding them gets
    ``HOP_STALE``; :meth:`hop` checks per call (two attribute reads) and refreshes itself.
    """

    def __init__(self, io: ControllerIO, capacity: int = DEMAND_CAPACITY,
                 frame_id: str = WORLD_FRAME) -> None:
        self.io = io
        self.frame_id = frame_id
        self.demands = DemandRing(io.config.dt_ns, capacity)
        self.outbox = np.zeros(OUTBOX_BYTES, dtype=np.uint8)
        #: Where :meth:`take` copies a LegState (the compiled call takes a writable buffer).
        self.inbox = np.zeros(4 * legs_wire(frame_id).template.size, dtype=np.uint8)
        self._legs = legs_wire(frame_id)
        self._legs_bounds = np.array(LEGS_BOUNDS, dtype=float)
        self.args = self._build()

    def _build(self) -> HopArgs:
        io = self.io
        ctrl = io.core.kernel
        config = HopConfig(io.config.dt_ns, io.config.monitor_every,
                           TOPIC_POSE_ESTIMATE not in io.skip, MAX_STAMP_NS, self._legs_bounds)
        return HopArgs(self.demands.slots, self._legs,
                       currents_wire(io.core.config.feedforward_model, self.frame_id),
                       config, ctrl, _scratch(ctrl))

    @property
    def stale(self) -> bool:
        """The core's kernel was replaced since :attr:`args` were built (``reconfigure``)."""
        return self.io.core.kernel is not self.args.ctrl

    def refresh(self) -> HopArgs:
        """Rebuild :attr:`args` from the adapter now (after a parameter change); return them.

        The old arguments are marked stale (``HOP_STALE``).
        """
        self.args.scratch.current[0] = 0
        self.args = self._build()
        return self.args

    def load(self) -> None:
        """Load the compiled hop (numba's cache) by a call that refuses at once: nothing changes.

        The first call of a process otherwise loads it inside a step.
        """
        run_hop(self.inbox, 0, 0, False, self.args, self.outbox)

    def hop(self, inbox: Bytes, length: int) -> int:
        """Hop the step after the adapter's last on ``inbox[:length]``; ``controller_hop``'s code.

        ``HOP_NOT_READY`` unless :attr:`ControllerIO.hop_ready`. On success the adapter is not
        yet told: call ``io.after_hop(step * dt_ns, step)`` (:meth:`take` does it all).
        """
        io = self.io
        if not io.hop_ready:
            return HOP_NOT_READY
        if self.stale:
            self.refresh()
        return run_hop(inbox, length, io.last_step + 1, io.saturated_any, self.args,
                       self.outbox)

    def take(self, data: bytes) -> Optional[Outputs]:
        """Take a LegState: the step's outputs if hopped (those ``on_lockstep_legs`` would give).

        None if refused: then the caller passes the same bytes to ``io.on_lockstep_legs``.
        """
        n = len(data)
        if n > self.inbox.size:
            return None
        self.inbox[:n] = np.frombuffer(data, dtype=np.uint8)
        size = self.hop(self.inbox, n)
        if size <= 0:
            return None
        step = self.io.last_step + 1
        first = (TOPIC_CURRENTS, self.outbox[:size].tobytes())
        return [first] + self.io.after_hop(step * self.io.config.dt_ns, step)

    def on_demand(self, data: bytes, decoded: Optional[wire.Motion] = None) -> Outputs:
        """Take a demand: the adapter stores it (``on_lockstep_demand``'s outputs), the ring too.

        The ring gets the adapter's own decoded demand, so the two hold the same values
        (``decoded``: as ``on_lockstep_demand`` takes it).
        """
        before = self.io.latest_demand
        out = self.io.on_lockstep_demand(data, decoded)
        motion = self.io.latest_demand
        if motion is not None and motion is not before:
            self.demands.put(motion)
        return out
