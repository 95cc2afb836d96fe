"""The in-process engine's block path: the lockstep loop compiled between the steps Python needs.

The message path of :mod:`stewart_sim.engines.inprocess` runs every step through the three
adapters: ~25 us of Python and ~3.4 CDR messages per 1 ms step around ~20 us of compiled
cores. Most steps are alike, though: a demand, a LegState, a command, no event, no status.
This path steps those in compiled *segments* — per step the controller's compiled step on
the step's demand and the plant's last readings, then the plant's drive step
(:func:`_segment`, the loop of :mod:`stewart_sim.engines.offline` with its inputs and outputs
as arrays) — and encodes a segment's fixed-size messages a block at a time
(:mod:`stewart_ros.wire`'s row encoders, held to the per-message encoders byte for byte) into
the bag (:meth:`stewart_sim.bags.BagWriter.write_block`).

**The rule that keeps the bag identical to the message path's.** A step is stepped by the
message path itself (the adapters, unchanged) whenever it is not a plain step:

* the first step and the end step (a segment holds at most :data:`SEGMENT_STEPS` steps; the
  periodic statuses of its steps come from the adapters' own ``status_of``, with the step's
  recorded outputs: nothing else of a status changes on a plain step);
* a step whose demand is not finite or is beyond :data:`~stewart_control.controller_io.
  DEMAND_BOUNDS`, or whose readings are not finite or beyond ``LEGS_BOUNDS`` (a superset of
  what the controller's adapter refuses: those steps go to the adapter, which decides);
* a step on which the controller's compiled step reports an event or the saturated legs
  change: the segment restores the controller's state and output records as they were
  before that step (their bytes) and leaves the step to the message path;
* a step whose command the drive rejects (the state unchanged; the message path then
  reports it as it does), and the step after one where the drive's soft limits acted or a
  leg touched an end stop (the plant adapter's events);
* every step while the plant is not running (waiting, on an end stop, finished) or its soft
  limits' report is still open.

Whole runs take the message path when the block path cannot be equal: sensor noise (drawn
by the plant core's generator per step), a recorded ``/plant/markers``, steps of different
lengths in plant, controller and trajectory, or no end step (:func:`block_path_refusal` says
why). A recorded ``/tracker/pose`` is written from the segment's true poses, one
:meth:`~stewart_sim.plant.tracker.PoseTracker.message` per sampled step in step order: the
tracker's generator is its own and draws only there, so it draws what the message path's
:meth:`PlantIO.outputs` would, in the same order. The trajectory publishes a block at a time
(:meth:`TrajectoryIO.demand_block`, the same demands and statuses as its ``on_tick``), and the
controller takes each demand through the CDR bytes, as it would receive them
(:func:`stewart_ros.wire.decode_motion_rows`, the scalar decoder's bits).
"""
from __future__ import annotations

from typing import Any, List, NamedTuple, Optional, Protocol, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

from stewart_control.controller import Kernel, compiled_step
from stewart_control.controller_io import DEMAND_BOUNDS, LEGS_BOUNDS, ControllerIO
from stewart_model import kernels
from stewart_model.errors import StewartError
from stewart_ros import wire
from stewart_ros.topics import (TOPIC_CLOCK, TOPIC_CONTROLLER_STATUS, TOPIC_CURRENTS,
                                TOPIC_DEMAND, TOPIC_PLANT_STATUS,
                                TOPIC_DEMAND_JOINT_STATES, TOPIC_JOINT_STATES, TOPIC_LEG_STATE,
                                TOPIC_MARKERS, TOPIC_POSE_ESTIMATE, TOPIC_TRACKER_POSE,
                                TOPIC_TRUE_MOTION)
from stewart_sim.plant import drive_kernel
from stewart_sim.plant.adapter import PlantIO
from stewart_sim.trajectory.adapter import TrajectoryIO

from numba import njit

__all__ = ['BlockLoop', 'block_path_refusal', 'step_plant', 'SegmentRecord', 'new_record',
           'run_segment',
           'SEG_DONE', 'SEG_LEGS', 'SEG_CONTROLLER', 'SEG_PLANT_REJECTED', 'SEG_PLANT_FAILED',
           'SEG_PLANT_EVENT', 'SEGMENT_STEPS']

Array = NDArray[np.float64]
_ROWS = len(kernels.OUT_ROWS)           # the outputs' rows of the drive's array; readings follow
_POSE, _TWIST = kernels.OUT_ROWS.index('pose'), kernels.OUT_ROWS.index('twist')
_ACCEL, _STOP = kernels.OUT_ROWS.index('accel'), kernels.OUT_ROWS.index('end_stop_force_n')
_REJECTED = drive_kernel.DRIVE_REJECTED

#: Why a segment stopped (the second value :func:`run_segment` returns): all its steps done;
#: before a step whose readings the adapter must judge; before a step whose controller step
#: had an event or changed the saturated legs (its records restored); before a step whose
#: command the drive rejected (controller restored, plant unchanged); at a failed plant step
#: (the plant's state is not that of a step: the run ends); after a plant step whose outputs
#: carry a plant event (soft limits, end stop).
SEG_DONE, SEG_LEGS, SEG_CONTROLLER, SEG_PLANT_REJECTED, SEG_PLANT_FAILED, SEG_PLANT_EVENT = \
    range(6)


class PlantKernel(NamedTuple):
    """The plant core's drive-step arguments after the command (``PlantCore.kernel_arrays``)."""

    x: Array
    h_s: float
    substeps: int
    legs: Array
    constants: Array
    workspace: Array
    drive: Array
    drive_state: Array


class SegmentRecord(NamedTuple):
    """A segment's inputs (first five) and each step's outputs, one row per step."""

    t_s: Array                      # (N,) the controller's step time: stamp [ns] * 1e-9
    pose: Array                     # (N, 6) decoded demands
    twist: Array
    accel: Array
    monitor: NDArray[np.bool_]      # (N,) the controller computes the estimate's condition
    total_a: Array                  # (N, 6) the command
    feedforward_a: Array
    feedback_a: Array
    saturated: NDArray[np.uint8]
    demanded_length_m: Array
    demanded_velocity_m_s: Array
    demanded_force_n: Array
    estimate_pose: Array            # (N, 6)
    estimate_converged: NDArray[np.uint8]
    estimate_iterations: NDArray[np.int64]
    estimate_residual_m: Array
    estimate_condition: Array
    demand_valid: NDArray[np.uint8]         # (N,) what a status of the step reports
    legs_fresh: NDArray[np.uint8]
    saturation_events: NDArray[np.int64]
    rejected_demands: NDArray[np.int64]
    readings: Array                 # (N, 3, 6) length, velocity, force after the plant step
    motion: Array                   # (N, 3, 6) true pose, twist, accel after the plant step


def new_record(n: int) -> SegmentRecord:
    """Arrays for segments of up to ``n`` steps."""
    f6 = [np.zeros((n, 6)) for _ in range(10)]
    return SegmentRecord(np.zeros(n), f6[0], f6[1], f6[2], np.zeros(n, dtype=np.bool_), f6[3],
                         f6[4], f6[5], np.zeros((n, 6), dtype=np.uint8), f6[6], f6[7], f6[8],
                         f6[9], np.zeros(n, dtype=np.uint8), np.zeros(n, dtype=np.int64),
                         np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.uint8),
                         np.zeros(n, dtype=np.uint8), np.zeros(n, dtype=np.int64),
                         np.zeros(n, dtype=np.int64), np.zeros((n, 3, 6)), np.zeros((n, 3, 6)))


@njit(cache=True, nogil=True, error_model='numpy')
def _plain_readings(out: Array, bounds: Array) -> bool:
    """Return True when every reading is finite and within its bound (length, speed, force)."""
    for r in range(3):
        for j in range(6):
            if not abs(out[_ROWS + r, j]) <= bounds[r]:
                return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def _keep(i: int, ctrl: Kernel, out: Array, rec: SegmentRecord) -> None:
    """Copy step ``i``'s command, estimate and plant outputs into the record's row ``i``."""
    o, st = ctrl.output[0], ctrl.state[0]
    for j in range(6):
        rec.total_a[i, j] = o.total_a[j]
        rec.feedforward_a[i, j] = o.feedforward_a[j]
        rec.feedback_a[i, j] = o.feedback_a[j]
        rec.saturated[i, j] = o.saturated[j]
        rec.demanded_length_m[i, j] = o.demanded_length_m[j]
        rec.demanded_velocity_m_s[i, j] = o.demanded_velocity_m_s[j]
        rec.demanded_force_n[i, j] = o.demanded_force_n[j]
        rec.estimate_pose[i, j] = st.estimate[j]
        for r in range(3):
            rec.readings[i, r, j] = out[_ROWS + r, j]
        rec.motion[i, 0, j] = out[_POSE, j]
        rec.motion[i, 1, j] = out[_TWIST, j]
        rec.motion[i, 2, j] = out[_ACCEL, j]
    rec.estimate_converged[i] = st.fk_converged
    rec.estimate_iterations[i] = st.fk_iterations
    rec.estimate_residual_m[i] = st.fk_residual_m
    rec.estimate_condition[i] = o.estimate_condition
    rec.demand_valid[i] = o.demand_valid
    rec.legs_fresh[i] = o.legs_fresh
    rec.saturation_events[i] = st.saturation_events
    rec.rejected_demands[i] = st.rejected_demands


@njit(cache=True, nogil=True, error_model='numpy')
def _segment(n: int, dt: float, ctrl: Kernel, plant: PlantKernel, out: Array, soft: bool,
             t_model: Array, saturated_before: bool, legs_bounds: Array,
             records: Tuple[Any, Any, Any, Any], rec: SegmentRecord) -> Tuple[int, int]:
    """Step rows ``0 .. n - 1`` of ``rec``; return ``(steps done, why it stopped)``.

    ``out``: the drive's output array, the current readings in its last rows; ``t_model``: the
    plant model's time; ``records``: the controller's state and output records as bytes and
    two arrays of their size to restore them from.
    """
    st_bytes, out_bytes, st_saved, out_saved = records
    total = ctrl.output[0].total_a
    x, ds = plant.x, plant.drive_state
    for i in range(n):
        if not _plain_readings(out, legs_bounds):
            return i, SEG_LEGS
        st_saved[:] = st_bytes
        out_saved[:] = out_bytes
        ev = compiled_step(rec.t_s[i], rec.pose[i], rec.twist[i], rec.accel[i], out[_ROWS],
                           out[_ROWS + 1], True, True, rec.monitor[i], ctrl.legs,
                           ctrl.constants, ctrl.config, ctrl.state, ctrl.output, ctrl.scratch)
        saturated = False
        for j in range(6):
            saturated = saturated or ctrl.output[0].saturated[j] != 0
        if ev != 0 or saturated != saturated_before:
            st_bytes[:] = st_saved
            out_bytes[:] = out_saved
            return i, SEG_CONTROLLER
        status = drive_kernel.plant_drive_step(x, total, plant.h_s, plant.substeps, plant.legs,
                                               plant.constants, plant.workspace, plant.drive,
                                               ds, out, True, True, soft)
        if status != 0:
            st_bytes[:] = st_saved
            out_bytes[:] = out_saved
            return i, SEG_PLANT_REJECTED if status == _REJECTED else SEG_PLANT_FAILED
        t_model[0] += dt                  # PlantModel.advance_drive: t += dt per step
        _keep(i, ctrl, out, rec)
        event = drive_kernel.state_record(ds).soft_limited_legs != 0.0
        for j in range(6):
            event = event or out[_STOP, j] != 0.0
        if event:
            return i + 1, SEG_PLANT_EVENT
    return n, SEG_DONE


# Called through an Any: mypy types a numba dispatcher's call without its parameters.
_run_segment: Any = _segment


def run_segment(n: int, dt_s: float, ctrl: Kernel, plant: PlantKernel, out: Array,
                soft: bool, t_model: Array, saturated_before: bool, legs_bounds: Array,
                records: Tuple[Any, Any, Any, Any], rec: SegmentRecord) -> Tuple[int, int]:
    """Step ``n`` plain steps compiled (:func:`_segment`); ``(steps done, SEG_* reason)``."""
    done, why = _run_segment(n, dt_s, ctrl, plant, out, soft, t_model, saturated_before,
                             legs_bounds, records, rec)
    return int(done), int(why)


# ---------------------------------------------------------------------------------------------
# The loop: message-path steps and compiled segments
# ---------------------------------------------------------------------------------------------
Outputs = List[Tuple[str, bytes]]
#: Longest segment (the record's rows); segments also end at every status step.
SEGMENT_STEPS = 1024


class Sink(Protocol):
    """What the loop writes into (the in-process engine's recorder)."""

    topics: frozenset
    now_ns: int

    def write(self, outputs: Outputs) -> None: ...

    def write_rows(self, topic: str, stamp_ns: NDArray[np.int64],
                   rows: NDArray[np.uint8]) -> None: ...


def step_plant(plant: PlantIO, control: Sequence[Tuple[str, bytes]]) -> List[Tuple[str, bytes]]:
    """Apply the controller's command (among its outputs ``control``); the plant's outputs.

    Lockstep never steps without its command: a missing or refused one is an error naming
    the step (both engines' message loops).
    """
    k = plant.step_index
    command = next((d for t, d in control if t == TOPIC_CURRENTS), None)
    if command is None:
        raise StewartError(f'no command for step {k}: the controller waits for the '
                           f'demand stamped {plant.stamp_ns} ns')
    applied, outputs = plant.on_lockstep_command(command)
    if not applied:
        raise StewartError(f'the plant did not apply the command of step {k}: {plant.message}')
    return outputs


def block_path_refusal(plant: PlantIO, ctrl: ControllerIO, traj: TrajectoryIO) -> str:
    """Why the block path cannot give the message path's bag for these adapters ('' if it can).

    The adapters' ``skip`` must be set (what is not recorded is not built).
    """
    core = plant.core
    noise = core.sensor
    dt_ns = int(round(core.dt_s * 1e9))
    reasons = [
        (bool(noise.length_noise_m or noise.velocity_noise_m_s or noise.force_noise_n),
         "sensor noise is drawn per step by the plant core's generator"),
        (TOPIC_MARKERS not in plant.skip, '/plant/markers is recorded'),
        (not (ctrl.config.dt_ns == traj.config.dt_ns == dt_ns),
         'plant, controller and trajectory step at different rates'),
        (not plant.config.end_step or plant.config.timing_mode != 'lockstep',
         'not a lockstep run with an end step'),
        (traj.profile is None, 'no profile'),
    ]
    return '; '.join(text for refused, text in reasons if refused)


class _Demands:
    """The demands published so far from the first one not yet used: bytes and decoded."""

    def __init__(self, traj: TrajectoryIO, ctrl_z0: float, sink: Optional[Sink],
                 dt_ns: int) -> None:
        self.traj, self.z0, self.sink, self.dt_ns = traj, ctrl_z0, sink, dt_ns
        self.first = 0
        self.last = -1                                    # newest step published
        self.rows = np.zeros((0, 0), dtype=np.uint8)
        self.values = np.zeros((0, 3, 6))                 # pose, twist, accel as decoded
        self.plain = np.zeros(0, dtype=bool)              # finite and within DEMAND_BOUNDS

    def publish(self, through: int, keep_from: int) -> None:
        """Publish through step ``through`` (the trajectory's end at most).

        The steps before ``keep_from`` (used) are dropped.
        """
        if through <= self.last:
            return
        through += SEGMENT_STEPS     # a segment's worth at a time (the bytes are the same)
        if self.traj.config.end_step:
            through = min(through, self.traj.config.end_step)
        if through <= self.last:
            return
        first, pose, twist, accel, statuses = self.traj.demand_block(through)
        n = len(pose)
        stamps = (first + np.arange(n, dtype=np.int64)) * self.dt_ns
        rows = wire.motion_rows(stamps, pose, twist, accel, self.traj.neutral_height_m)
        if self.sink is not None:
            self.sink.write_rows(TOPIC_DEMAND, stamps, rows)
            self.sink.write(statuses)
        decoded = np.stack(wire.decode_motion_rows(rows, self.z0), axis=1)
        plain = np.ones(n, dtype=bool)
        for part, bound in enumerate(DEMAND_BOUNDS):
            plain &= np.all(np.abs(decoded[:, part]) <= bound, axis=1)
        cut = max(keep_from - self.first, 0)
        if self.rows.shape[1] != rows.shape[1]:
            self.rows = np.zeros((0, rows.shape[1]), dtype=np.uint8)
        self.rows = np.concatenate((self.rows[cut:], rows))
        self.values = np.concatenate((self.values[cut:], decoded))
        self.plain = np.concatenate((self.plain[cut:], plain))
        self.first += cut
        self.last = first + n - 1

    def data(self, step: int) -> Optional[bytes]:
        """CDR bytes of the demand of ``step`` (None if not published)."""
        i = step - self.first
        return self.rows[i].tobytes() if 0 <= i < len(self.rows) and step <= self.last \
            else None

    def plain_steps(self, step: int, n: int) -> int:
        """How many of the ``n`` steps from ``step`` have a published, plain demand."""
        i = step - self.first
        ok = self.plain[i:i + n]
        bad = np.flatnonzero(~ok)
        return int(bad[0]) if bad.size else len(ok)


class BlockLoop:
    """The lockstep loop of one in-process run on the block path (module docstring).

    Parameters
    ----------
    plant, ctrl, traj
        The engine's adapters, their ``skip`` set, before any step; nothing refused by
        :func:`block_path_refusal`.
    sink
        Where the messages go (None: no bag; the messages the loop itself needs are built).
    """

    def __init__(self, plant: PlantIO, ctrl: ControllerIO, traj: TrajectoryIO,
                 sink: Optional[Sink]) -> None:
        self.plant, self.ctrl, self.traj, self.sink = plant, ctrl, traj, sink
        self.dt_ns = ctrl.config.dt_ns
        self.end_step = plant.config.end_step
        self.demands = _Demands(traj, ctrl.neutral_height_m, sink, self.dt_ns)
        self.rec = new_record(SEGMENT_STEPS)
        self.legs_bounds = np.array(LEGS_BOUNDS, dtype=float)
        kernel = ctrl.core.kernel
        self._saved = (np.empty_like(kernel.state.view(np.uint8)),
                       np.empty_like(kernel.output.view(np.uint8)))
        self.out = np.empty((drive_kernel.DRIVE_OUT_ROWS, 6))
        self.segments = self.segment_steps = 0

    def load_kernel(self) -> None:
        """Load the compiled segment (numba's cache) by a call of no steps: nothing changes.

        The first call of a process otherwise loads it (≈ 0.2 s) inside the first segment.
        """
        core, kernel = self.plant.core, self.ctrl.core.kernel
        records = (kernel.state.view(np.uint8), kernel.output.view(np.uint8), *self._saved)
        run_segment(0, core.dt_s, kernel, PlantKernel(*core.kernel_arrays()), self.out,
                    core.safety.soft_limits.enabled, np.zeros(1), self.ctrl.saturated_any,
                    self.legs_bounds, records, self.rec)

    def _emit(self, outputs: Outputs) -> None:
        if self.sink is not None:
            self.sink.now_ns = self.plant.stamp_ns
            self.sink.write(outputs)

    def run(self) -> None:
        """Step to the end (the plant's end step)."""
        plant = self.plant
        self.traj.take_tick(0)
        outputs = plant.outputs()
        self._emit(outputs)
        while True:
            k = plant.step_index
            new = self._segment(k) if self._may_segment(k) else None
            if new is None:
                new = self._message_step(k, outputs)
                if new is None:
                    return
            outputs = new
            self._emit(outputs)

    # -- steps by the message path ---------------------------------------------------------
    def _message_step(self, k: int, outputs: Outputs) -> Optional[Outputs]:
        """Step ``k`` through the adapters (the plant's outputs of ``k`` emitted).

        Returns the next step's outputs, or None at the end.
        """
        plant, ctrl = self.plant, self.ctrl
        self.demands.publish(k + self.traj.config.lookahead_steps, k)
        legs = next(d for t, d in outputs if t == TOPIC_LEG_STATE)
        demand = self.demands.data(k)
        if demand is not None:
            self._emit(ctrl.on_lockstep_demand(demand))
        control = ctrl.on_lockstep_legs(legs)
        self._emit(control)
        if plant.finished:
            return None
        return step_plant(plant, control)

    # -- compiled segments -----------------------------------------------------------------
    def _may_segment(self, k: int) -> bool:
        return 0 < k < self.end_step and self.plant.plain_running

    def _segment(self, k: int) -> Optional[Outputs]:
        """Step plain steps from ``k`` compiled.

        Returns the outputs of the step it stopped at (None: not one step taken).
        """
        k_end = min(self.end_step, k + SEGMENT_STEPS)
        self.demands.publish(k_end - 1 + self.traj.config.lookahead_steps, k)
        n = self.demands.plain_steps(k, k_end - k)
        if n == 0:
            return None
        done, why = self._run_compiled(k, n)
        if done:
            self._after(k, done)
        if why == SEG_PLANT_FAILED:
            raise StewartError(f'the plant step {k + done} failed in the compiled drive step '
                               '(not a finite state of the model)')
        return self.plant.outputs() if done else None

    def _run_compiled(self, k: int, n: int) -> Tuple[int, int]:
        """Fill the segment's inputs for steps ``k .. k + n - 1`` and run it."""
        plant, ctrl, rec = self.plant, self.ctrl, self.rec
        steps = k + np.arange(n, dtype=np.int64)
        i = k - self.demands.first
        values = self.demands.values[i:i + n]
        rec.t_s[:n] = (steps * self.dt_ns).astype(np.float64) * 1e-9   # as core_ns * 1e-9
        rec.pose[:n], rec.twist[:n], rec.accel[:n] = values[:, 0], values[:, 1], values[:, 2]
        rec.monitor[:n] = (steps % ctrl.config.monitor_every == 0) & \
            (TOPIC_POSE_ESTIMATE not in ctrl.skip)
        core = plant.core
        m = core.measurement
        out = self.out
        out[len(kernels.OUT_ROWS):] = (m.length_m, m.velocity_m_s, m.force_n)
        self._t_model = np.array([core.model.current_time_s])
        kernel = ctrl.core.kernel
        records = (kernel.state.view(np.uint8), kernel.output.view(np.uint8), *self._saved)
        self.segments += 1
        return run_segment(n, core.dt_s, kernel, PlantKernel(*core.kernel_arrays()), out,
                           core.safety.soft_limits.enabled, self._t_model, ctrl.saturated_any,
                           self.legs_bounds, records, rec)

    def _after(self, k: int, done: int) -> None:
        """Bring the adapters up to date after ``done`` compiled steps from ``k``.

        Then write the steps' messages.
        """
        self.segment_steps += done
        last = k + done - 1
        self.plant.after_block(done, self.out, float(self._t_model[0]))
        self.ctrl.after_block(last * self.dt_ns, last)
        if self.sink is not None:
            _write_segment(self.sink, self.plant, self.ctrl, k, done, self.dt_ns, self.rec)


def _write_segment(sink: Sink, plant: PlantIO, ctrl: ControllerIO, k: int, done: int,
                   dt_ns: int, rec: SegmentRecord) -> None:
    """Write the messages of ``done`` compiled steps from ``k``.

    The controller's of steps ``k ..``, the plant's of the steps they led to but the last
    (whose outputs the plant adapter builds).
    """
    steps = k + np.arange(done, dtype=np.int64)
    _write_controller(sink, ctrl, steps, steps * dt_ns, rec)
    _write_plant(sink, plant, steps[1:], steps[1:] * dt_ns, rec)


def _write_controller(sink: Sink, ctrl: ControllerIO, steps: NDArray[np.int64],
                      stamps: NDArray[np.int64], rec: SegmentRecord) -> None:
    """Write the controller's messages of ``steps`` (record rows ``0 .. len(steps) - 1``)."""
    topics = sink.topics
    done = len(steps)
    dl, dv, df = (rec.demanded_length_m[:done], rec.demanded_velocity_m_s[:done],
                  rec.demanded_force_n[:done])
    sink.write_rows(TOPIC_CURRENTS, stamps, wire.currents_rows(
        stamps, steps, rec.total_a[:done], rec.feedforward_a[:done], rec.feedback_a[:done],
        rec.saturated[:done], dl, dv, df, ctrl.core.config.feedforward_model))
    mon = np.flatnonzero(steps % ctrl.config.monitor_every == 0)
    if len(mon) and TOPIC_POSE_ESTIMATE in topics:
        sink.write_rows(TOPIC_POSE_ESTIMATE, stamps[mon], wire.pose_estimate_rows(
            stamps[mon], rec.estimate_pose[mon], ctrl.neutral_height_m,
            rec.estimate_converged[mon], rec.estimate_iterations[mon],
            rec.estimate_residual_m[mon], rec.estimate_condition[mon]))
    if len(mon) and TOPIC_DEMAND_JOINT_STATES in topics:
        sink.write_rows(TOPIC_DEMAND_JOINT_STATES, stamps[mon],
                        wire.joint_state_rows(stamps[mon], dl[mon], dv[mon], df[mon]))
    if TOPIC_CONTROLLER_STATUS in topics:        # the periodic statuses of these steps
        sink.write([(TOPIC_CONTROLLER_STATUS, ctrl.status_of(
            int(stamps[i]), bool(rec.demand_valid[i]), bool(rec.legs_fresh[i]),
            rec.saturated[i].astype(bool).tolist(), int(rec.saturation_events[i]),
            int(rec.rejected_demands[i])))
            for i in np.flatnonzero(steps % ctrl.config.status_every == 0).tolist()])


def _write_plant(sink: Sink, plant: PlantIO, steps: NDArray[np.int64],
                 stamps: NDArray[np.int64], rec: SegmentRecord) -> None:
    """Write the plant's outputs of ``steps``: those after record rows ``0 .. len(steps) - 1``.

    In the order of :meth:`PlantIO.outputs` (its markers are never recorded here).
    """
    topics = sink.topics
    n = len(steps)
    readings, motion = rec.readings[:n], rec.motion[:n]
    sink.write_rows(TOPIC_LEG_STATE, stamps, wire.leg_state_rows(
        stamps, readings[:, 0], readings[:, 1], readings[:, 2]))
    if TOPIC_CLOCK in topics:
        ticks = np.flatnonzero(steps % plant.config.clock_every == 0)
        if len(ticks):
            sink.write_rows(TOPIC_CLOCK, stamps[ticks], wire.clock_rows(stamps[ticks]))
    mon = np.flatnonzero(steps % plant.config.monitor_every == 0)
    if len(mon) and TOPIC_JOINT_STATES in topics:
        r = readings[mon]
        sink.write_rows(TOPIC_JOINT_STATES, stamps[mon],
                        wire.joint_state_rows(stamps[mon], r[:, 0], r[:, 1], r[:, 2]))
    if len(mon) and TOPIC_TRUE_MOTION in topics:
        mo = motion[mon]
        sink.write_rows(TOPIC_TRUE_MOTION, stamps[mon], wire.motion_rows(
            stamps[mon], mo[:, 0], mo[:, 1], mo[:, 2], plant.neutral_height_m))
    tracker = plant.tracker
    # The adapter's condition, not the sink's topics: the generator must draw exactly when
    # and in the order the message path's outputs() would (one measurement per sample).
    if tracker is not None and TOPIC_TRACKER_POSE not in plant.skip:
        sink.write([(TOPIC_TRACKER_POSE, tracker.message(int(stamps[i]), motion[i, 0]))
                    for i in np.flatnonzero(steps % tracker.every == 0).tolist()])
    if TOPIC_PLANT_STATUS in topics:             # off the end stops: no leg on one
        sink.write([(TOPIC_PLANT_STATUS, plant.status_of(int(step), [False] * 6))
                    for step in steps[steps % plant.config.status_every == 0].tolist()])
