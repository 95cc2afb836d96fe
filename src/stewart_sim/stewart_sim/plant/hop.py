"""The lockstep plant's compiled hop: one plain step from the command's bytes to the LegState's.

The DDS plant node takes the controller's ``ActuatorCurrents`` each step, applies it
(:meth:`stewart_sim.plant.adapter.PlantIO.on_lockstep_command`) and publishes the next step's
outputs, LegState first. Most steps are alike: a valid command for the current step, no
plant event. :func:`plant_hop` does such a *plain* step compiled, with no Python: it reads the
step and the six totals at the template's fixed offsets (:func:`stewart_ros.wire.
currents_template`), steps the drive once (``drive_kernel.plant_drive_step``, as
``PlantCore.step`` does) and writes the next step's LegState into an outbox at the offsets of
:func:`stewart_ros.wire.leg_state_template`. Anything else it refuses, leaving every array of
the plant as it was, and the caller hands the same bytes to ``on_lockstep_command``.

**Which steps are plain** (the rule of :mod:`stewart_sim.engines.block`, for one step): the
caller hops only while :attr:`PlantIO.hop_ready` holds (lockstep, running, off the end stops,
no soft-limit report, episode or rejection open, no sensor noise); the hop itself refuses a
message not in the template's layout (CDR header, frame_id), too short for the step and the
totals, for another step, with a total not finite or beyond the accepted current, a step the
drive rejects or fails, a step at or after the run's end, and any step while the event of
the last plain step is still pending. The bytes it accepts are exactly those
``wire.decode_currents`` decodes to the same step and totals (the model string is not read:
the plant does not use it).

**After the hops** :meth:`PlantHop.finish` (``PlantIO.after_hops``) leaves plant and adapter
as that many ``on_lockstep_command`` calls would have; ``PlantIO.outputs()`` then gives the
step's messages (LegState first: the same bytes as the hop's outbox). A plain step whose
outputs carry a plant event (the drive's soft limits acted, a leg on an end stop, the end
step reached: :data:`HOP_EVENT_SOFT_LIMITS` ...) is reported in ``HopProgress.events``, and
the hop refuses (:data:`HOP_EVENT_PENDING`) until the adapter has seen it (``finish``, then
``outputs()``, whose events decide the status and the mode). ``test/plant/test_plant_hop.py``
holds hop and adapter to the reference path byte for byte and bit for bit.
"""
from __future__ import annotations

import math
from typing import Any, List, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stewart_model import kernels
from stewart_ros import wire
from stewart_sim.plant import drive_kernel
from stewart_sim.plant.adapter import APPLIED_KEPT, PlantIO

__all__ = ['plant_hop', 'PlantHop', 'HopArgs', 'PlantDrive', 'HopWire', 'HopConfig',
           'HopSaved', 'HopScratch', 'HopProgress', 'hop_args',
           'HOP_SHORT', 'HOP_HEADER', 'HOP_FRAME', 'HOP_STEP', 'HOP_CURRENT', 'HOP_REJECTED',
           'HOP_FAILED', 'HOP_EVENT_PENDING', 'HOP_FINISHED', 'HOP_BUFFER', 'HOP_REFUSALS',
           'HOP_EVENT_SOFT_LIMITS', 'HOP_EVENT_END_STOP', 'HOP_EVENT_END_OF_RUN',
           'MAX_COMMAND_BYTES']

Array = NDArray[np.float64]
Bytes = NDArray[np.uint8]

#: Why :func:`plant_hop` refused a step (negative; a plain step returns the LegState's length).
#: In every case the plant's arrays and the hop's progress are as they were.
#: The message ends before the step and the six totals (``decode_currents`` calls it malformed).
HOP_SHORT = -1
#: Its first 4 bytes are not the template's CDR encapsulation (``00 01 00 00``).
HOP_HEADER = -2
#: Its frame_id (length word and text) is not the template's: the fields lie elsewhere.
HOP_FRAME = -3
#: Its step field is not the plant's step (a repeat, a conflict or a stale command).
HOP_STEP = -4
#: A total current is not finite or beyond ``max_command_current_a`` (the adapter rejects it).
HOP_CURRENT = -5
#: The drive step rejected the command (``drive_kernel.DRIVE_REJECTED``); state restored.
HOP_REJECTED = -6
#: The plant step failed (a ``kernels.PLANT_*`` status); state restored (the adapter raises).
HOP_FAILED = -7
#: The last plain step's event is not yet handed to the adapter (``PlantHop.finish``).
HOP_EVENT_PENDING = -8
#: The plant is at or after the run's end step: no more steps.
HOP_FINISHED = -9
#: ``length`` beyond the inbox, the outbox shorter than a LegState, or the message longer
#: than a kept command's row (:data:`MAX_COMMAND_BYTES`).
HOP_BUFFER = -10
#: The refusal codes by name (reports and tests).
HOP_REFUSALS = {HOP_SHORT: 'short', HOP_HEADER: 'header', HOP_FRAME: 'frame',
                HOP_STEP: 'step', HOP_CURRENT: 'current', HOP_REJECTED: 'rejected',
                HOP_FAILED: 'failed', HOP_EVENT_PENDING: 'event pending',
                HOP_FINISHED: 'finished', HOP_BUFFER: 'buffer'}

#: Events of a plain step (bits of ``HopProgress.events``): the adapter must see its outputs.
#: The drive's soft limits changed a current (``soft_limited_legs != 0``).
HOP_EVENT_SOFT_LIMITS = 1
#: A leg is on an end stop after the step (an end-stop force != 0).
HOP_EVENT_END_STOP = 2
#: The step reached the run's end step (the adapter finishes the run).
HOP_EVENT_END_OF_RUN = 4

#: Longest command the hop keeps for ``PlantIO.after_hops`` (bytes; longer: :data:`HOP_BUFFER`).
MAX_COMMAND_BYTES = 1024

_ROWS = len(kernels.OUT_ROWS)              # the drive's output rows; the readings follow
_STOP = kernels.OUT_ROWS.index('end_stop_force_n')
_NS = 1_000_000_000


class PlantDrive(NamedTuple):
    """The plant core's drive-step arguments after the command (``PlantCore.kernel_arrays``).

    The fields of :class:`stewart_sim.engines.block.PlantKernel`, defined here so that the
    plant node does not import the in-process engine (and the controller with it).
    """

    x: Array                # (12,) pose and twist, advanced in place
    h_s: float              # RK4 substep [s]
    substeps: int
    legs: Array             # the model's leg table
    constants: Array        # the packed platform
    workspace: Array        # the plant step's workspace (its state terms are a cache)
    drive: Array            # float view of the drive's constants (drive_kernel.DRIVE)
    drive_state: Array      # float view of the drive's state (drive_kernel.DRIVE_STATE)


class HopWire(NamedTuple):
    """Where the hop reads the command and writes the LegState (the wire templates' marks)."""

    header: Bytes           # (4,) the CDR encapsulation the command must start with
    frame: Bytes            # the command's frame_id string, its length word included
    frame_at: int           # its offset [byte]
    step_at: int            # offset of ActuatorCurrents.step (uint64) [byte]
    total_at: int           # offset of the 6 total currents (float64) [byte]
    leg_state: Bytes        # the LegState template (stamp and readings zero)
    sec_at: int             # offsets of its stamp's sec (int32), nanosec (uint32) [byte]
    nanosec_at: int
    readings_at: int        # offset of its 18 float64: length, velocity, force [byte]


class HopConfig(NamedTuple):
    """The plant's step facts the hop needs (a snapshot of ``PlantCore`` and ``PlantIO``)."""

    dt_s: float             # the step [s] (the model's time advances by it)
    dt_ns: int              # the step [ns] (stamps are step * dt_ns)
    max_current_a: float    # SafetyConfig.max_command_current_a [A]
    soft: bool              # the drive's soft limits enabled
    end_step: int           # the run's end step (0: none)


class HopSaved(NamedTuple):
    """Copies of what a drive step writes, to restore after a refused (failed) step."""

    x: Array
    drive_state: Array
    workspace: Array
    out: Array


class HopScratch(NamedTuple):
    """Byte buffers and their numeric views (the same memory): the fields' bits, aligned."""

    step_bytes: Bytes       # (8,)
    step: NDArray[np.int64]     # (1,) view: the command's step
    total_bytes: Bytes      # (48,)
    total_a: Array          # (6,) view: the command's totals [A]
    reading_bytes: Bytes    # (144,)
    readings: Array         # (18,) view: the next step's length [m], velocity [m/s], force [N]


class HopProgress(NamedTuple):
    """What the plain hops since :meth:`PlantHop.begin` did besides the plant's arrays."""

    out: Array              # (DRIVE_OUT_ROWS, 6) the drive's array of the last plain step
    t_model_s: Array        # (1,) the model's time after it [s]
    steps: NDArray[np.int64]        # (1,) plain steps since begin
    events: NDArray[np.int64]       # (1,) HOP_EVENT_* bits of the last plain step (0: none)
    kept: Bytes             # (APPLIED_KEPT, MAX_COMMAND_BYTES) the commands, row step % kept
    kept_length: NDArray[np.int64]  # (APPLIED_KEPT,) their lengths [byte]


class HopArgs(NamedTuple):
    """Everything :func:`plant_hop` takes besides the message and the step (one argument)."""

    plant: PlantDrive
    wire: HopWire
    config: HopConfig
    saved: HopSaved
    scratch: HopScratch
    progress: HopProgress


# ---------------------------------------------------------------------------------------------
# The compiled hop
# ---------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True, error_model='numpy')
def _layout_refusal(inbox: Bytes, length: int, w: HopWire) -> int:
    """Return 0 if the message has the template's layout up to the totals, else a refusal.

    The header and the frame string equal the template's: ``decode_currents`` then finds the
    step and the totals at the template's offsets (it reads them after the frame).
    """
    if length < w.total_at + 48:
        return HOP_SHORT
    for i in range(4):
        if inbox[i] != w.header[i]:
            return HOP_HEADER
    for i in range(w.frame.size):
        if inbox[w.frame_at + i] != w.frame[i]:
            return HOP_FRAME
    return 0


@njit(cache=True, nogil=True, error_model='numpy')
def _decode(inbox: Bytes, w: HopWire, s: HopScratch) -> None:
    """Copy the step's and the totals' bytes into the scratch (their bits, as frombuffer)."""
    for i in range(8):
        s.step_bytes[i] = inbox[w.step_at + i]
    for i in range(48):
        s.total_bytes[i] = inbox[w.total_at + i]


@njit(cache=True, nogil=True, error_model='numpy')
def _command_refusal(s: HopScratch, step: int, limit_a: float) -> int:
    """Return 0 for a command of ``step`` that ``PlantCore.check_command`` accepts."""
    if s.step[0] != step:          # int64 bits: a uint64 beyond 2**63 is negative, never a step
        return HOP_STEP
    for i in range(6):
        v = s.total_a[i]
        if not (math.isfinite(v) and abs(v) <= limit_a):
            return HOP_CURRENT
    return 0


@njit(cache=True, nogil=True, error_model='numpy')
def _save(p: PlantDrive, out: Array, saved: HopSaved) -> None:
    """Copy what the drive step writes in place (it may write before it refuses or fails)."""
    saved.x[:] = p.x
    saved.drive_state[:] = p.drive_state
    saved.workspace[:] = p.workspace
    saved.out[:] = out


@njit(cache=True, nogil=True, error_model='numpy')
def _restore(p: PlantDrive, out: Array, saved: HopSaved) -> None:
    """Put back what :func:`_save` copied: the plant as before the refused step."""
    p.x[:] = saved.x
    p.drive_state[:] = saved.drive_state
    p.workspace[:] = saved.workspace
    out[:] = saved.out


@njit(cache=True, nogil=True, error_model='numpy')
def _events(out: Array, drive_state: Array, next_step: int, end_step: int) -> int:
    """Return the HOP_EVENT_* bits of a plain step's outputs (what ``PlantIO._events`` notes)."""
    events = 0
    if drive_kernel.state_record(drive_state).soft_limited_legs != 0.0:
        events |= HOP_EVENT_SOFT_LIMITS
    for j in range(6):
        if out[_STOP, j] != 0.0:
            events |= HOP_EVENT_END_STOP
            break
    if end_step > 0 and next_step >= end_step:
        events |= HOP_EVENT_END_OF_RUN
    return events


@njit(cache=True, nogil=True, error_model='numpy')
def _put_u32(outbox: Bytes, at: int, value: int) -> None:
    """Write ``value`` (0 .. 2**32 - 1; an int32 stamp's sec is non-negative) little endian."""
    for i in range(4):
        outbox[at + i] = (value >> (8 * i)) & 0xFF


@njit(cache=True, nogil=True, error_model='numpy')
def _encode_leg_state(outbox: Bytes, stamp_ns: int, out: Array, w: HopWire,
                      s: HopScratch) -> int:
    """Write ``encode_leg_state(stamp_ns, readings)`` into ``outbox``; return its length."""
    n = w.leg_state.size
    outbox[:n] = w.leg_state
    _put_u32(outbox, w.sec_at, stamp_ns // _NS)
    _put_u32(outbox, w.nanosec_at, stamp_ns % _NS)
    for r in range(3):
        for j in range(6):
            s.readings[6 * r + j] = out[_ROWS + r, j]
    for i in range(144):
        outbox[w.readings_at + i] = s.reading_bytes[i]
    return n


@njit(cache=True, nogil=True, error_model='numpy')
def _keep(inbox: Bytes, length: int, step: int, g: HopProgress) -> None:
    """Keep the applied command's bytes by step (``PlantIO.after_hops`` fills ``_applied``)."""
    row = step % g.kept_length.size
    g.kept[row, :length] = inbox[:length]
    g.kept_length[row] = length


@njit(cache=True, nogil=True, error_model='numpy')
def _buffer_refusal(inbox: Bytes, length: int, outbox: Bytes, a: HopArgs, step: int) -> int:
    """Return 0 if the buffers hold the message and the LegState and the run goes on."""
    if a.progress.events[0] != 0:
        return HOP_EVENT_PENDING
    if a.config.end_step > 0 and step >= a.config.end_step:
        return HOP_FINISHED
    if length < 0 or length > inbox.size or length > a.progress.kept.shape[1] \
            or outbox.size < a.wire.leg_state.size:
        return HOP_BUFFER
    return 0


@njit(cache=True, nogil=True, error_model='numpy')
def plant_hop(inbox: Bytes, length: int, step: int, a: HopArgs, outbox: Bytes) -> int:
    """Do one plain lockstep step of the plant from the command's bytes, or refuse it.

    Parameters
    ----------
    inbox : uint8 array
        The taken ``ActuatorCurrents`` message in its first ``length`` bytes.
    step : int
        The plant's current step (``PlantCore.step_index`` plus the plain hops since
        :meth:`PlantHop.begin`).
    a : HopArgs
        The plant's arrays and the hop's facts (:meth:`PlantHop.begin`).
    outbox : uint8 array
        Receives the next step's ``LegState`` (at least the template's length).

    Returns
    -------
    int
        A plain step: the LegState's length in ``outbox`` (> 0); the drive stepped once, the
        model's time advanced by ``dt_s``, the command kept, ``progress.events`` the step's
        HOP_EVENT_* bits. A refusal: a negative ``HOP_*`` code, every array as it was.
    """
    g = a.progress
    why = _buffer_refusal(inbox, length, outbox, a, step)
    if why == 0:
        why = _layout_refusal(inbox, length, a.wire)
    if why != 0:
        return why
    _decode(inbox, a.wire, a.scratch)
    why = _command_refusal(a.scratch, step, a.config.max_current_a)
    if why != 0:
        return why
    p = a.plant
    _save(p, g.out, a.saved)
    status = drive_kernel.plant_drive_step(
        p.x, a.scratch.total_a, p.h_s, p.substeps, p.legs, p.constants, p.workspace, p.drive,
        p.drive_state, g.out, True, True, a.config.soft)
    if status != 0:
        _restore(p, g.out, a.saved)
        return HOP_REJECTED if status == drive_kernel.DRIVE_REJECTED else HOP_FAILED
    g.t_model_s[0] += a.config.dt_s           # PlantCore._integrate: t + dt per step
    g.steps[0] += 1
    _keep(inbox, length, step, g)
    g.events[0] = _events(g.out, p.drive_state, step + 1, a.config.end_step)
    return _encode_leg_state(outbox, (step + 1) * a.config.dt_ns, g.out, a.wire, a.scratch)


# Called through an Any: mypy types a numba dispatcher's call without its parameters.
_plant_hop: Any = plant_hop


# ---------------------------------------------------------------------------------------------
# Building the arguments from a PlantIO
# ---------------------------------------------------------------------------------------------
def _hop_wire(feedforward_model: str) -> HopWire:
    """Return the command's and the LegState's offsets from the wire templates."""
    cmd = wire.currents_template(feedforward_model)
    frame_at, frame_size = cmd.strings[0]
    legs = wire.leg_state_template()
    return HopWire(cmd.data[:4].copy(), cmd.data[frame_at:frame_at + frame_size].copy(),
                   frame_at, cmd.marks[2], cmd.marks[3], legs.data.copy(), legs.marks[0],
                   legs.marks[1], legs.marks[2])


def _scratch() -> HopScratch:
    step, total, readings = np.zeros(8, np.uint8), np.zeros(48, np.uint8), \
        np.zeros(144, np.uint8)
    return HopScratch(step, step.view(np.int64), total, total.view(np.float64), readings,
                      readings.view(np.float64))


def _config(io: PlantIO) -> HopConfig:
    """Return a snapshot of the step facts of ``io`` (``core.safety``, ``io.config``)."""
    core = io.core
    return HopConfig(core.dt_s, int(round(core.dt_s * 1e9)),
                     float(core.safety.max_command_current_a),
                     bool(core.safety.soft_limits.enabled), int(io.config.end_step))


def hop_args(io: PlantIO, progress: HopProgress) -> HopArgs:
    """Return the hop's arguments for ``io``'s plant now, with ``progress`` (fresh arrays).

    The plant's arrays are those of ``PlantCore.kernel_arrays()`` (a reset replaces the
    model's state array: arguments built before one must not be used after it); the
    configuration is a snapshot of ``core.safety`` and ``io.config``.
    """
    plant = PlantDrive(*io.core.kernel_arrays())
    saved = HopSaved(np.empty_like(plant.x), np.empty_like(plant.drive_state),
                     np.empty_like(plant.workspace), np.empty_like(progress.out))
    # The frame and offsets do not depend on the model string, which the hop does not read.
    return HopArgs(plant, _hop_wire('enhanced'), _config(io), saved, _scratch(), progress)


def _progress() -> HopProgress:
    return HopProgress(np.zeros((drive_kernel.DRIVE_OUT_ROWS, 6)), np.zeros(1),
                       np.zeros(1, np.int64), np.zeros(1, np.int64),
                       np.zeros((APPLIED_KEPT, MAX_COMMAND_BYTES), np.uint8),
                       np.zeros(APPLIED_KEPT, np.int64))


class PlantHop:
    """The compiled hop's arguments for one :class:`PlantIO`, and the bookkeeping around it.

    Use::

        hop = PlantHop(io)
        if io.hop_ready:
            args, k = hop.begin(), io.step_index
            n = plant_hop(inbox, length, k, args, outbox)   # compiled; k + 1 after a plain one
            ...                                          # (refused: nothing changed)
            hop.finish()          # io as after those on_lockstep_command calls
            outputs = io.outputs()  # the step's messages; [0] is the outbox's LegState

    ``begin`` takes the plant's arrays anew (valid across resets); the hops between
    ``begin`` and ``finish`` must all be of this ``io``, nothing else stepping it.
    """

    def __init__(self, io: PlantIO) -> None:
        self.io = io
        self.progress = _progress()
        self.args = hop_args(io, self.progress)
        self.outbox = np.zeros(self.args.wire.leg_state.size, np.uint8)
        self._inbox = np.zeros(MAX_COMMAND_BYTES, np.uint8)

    def begin(self) -> HopArgs:
        """Start hops from the plant's current state; return the kernel's arguments."""
        core, g = self.io.core, self.progress
        # Anew each time: a reset replaces the model's state array; safety may be replaced.
        self.args = self.args._replace(plant=PlantDrive(*core.kernel_arrays()),
                                       config=_config(self.io))
        g.t_model_s[0] = core.model.current_time_s
        g.steps[0] = 0
        g.events[0] = 0
        return self.args

    def commands(self) -> List[bytes]:
        """Return the commands of the plain hops since :meth:`begin` (at most the last 64)."""
        g, k0 = self.progress, self.io.step_index
        steps = int(g.steps[0])
        rows = [s % APPLIED_KEPT for s in range(k0 + max(0, steps - APPLIED_KEPT),
                                                     k0 + steps)]
        return [g.kept[r, :g.kept_length[r]].tobytes() for r in rows]

    def finish(self) -> int:
        """Bring ``io`` up to date after the hops since :meth:`begin`; return their number."""
        g = self.progress
        steps = int(g.steps[0])
        if steps:
            self.io.after_hops(steps, g.out, float(g.t_model_s[0]), self.commands())
        g.steps[0] = 0
        g.events[0] = 0
        return steps

    def hop(self, data: bytes) -> int:
        """One hop from Python (tests, a Python loop): :func:`plant_hop` on ``data``.

        Between :meth:`begin` and :meth:`finish`; the LegState is in :attr:`outbox`.
        """
        n = len(data)
        if n > self._inbox.size:
            return HOP_BUFFER
        self._inbox[:n] = np.frombuffer(data, np.uint8)
        k = self.io.step_index + int(self.progress.steps[0])
        return int(_plant_hop(self._inbox, n, k, self.args, self.outbox))
