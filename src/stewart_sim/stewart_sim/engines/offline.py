"""The offline closed loop: plant core, controller and demands stepped in compiled blocks.

A lockstep simulation without transport and without messages, for studies and optimisation
loops that need the trajectory of a run rather than its bag: the plant core
(:class:`stewart_sim.plant.core.PlantCore`) and the controller
(:class:`stewart_control.controller.Controller`) are the objects the engines step, and one
compiled call advances both through a block of demands. Per step ``k`` (time ``k dt``):
the controller's compiled step on demand ``k`` and the plant's last readings, then the
plant's compiled drive step with the controller's total currents — exactly what a Python
loop of ``Controller.step_arrays`` and ``PlantCore.step`` computes, bit for bit (a test),
without ~15 us of Python per step.

The loop returns to Python where Python has work: a step whose controller reports an event
(its texts, or the error it raises, come from :meth:`Controller.step_events` and the plant
then steps from Python), and a plant step that fails (re-run from Python, which raises the
plant core's own error); it then goes on compiled. What it cannot run compiled it refuses
with a clear error: sensor noise (drawn by the plant core's numpy generator). Both objects
are left as a Python loop would leave them, so the loop and Python stepping can be mixed.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, List, NamedTuple, Tuple

import numpy as np
from numpy.typing import NDArray

from stewart_control.controller import Controller, Kernel, compiled_step
from stewart_model import kernels

from stewart_sim.plant import drive_kernel
from stewart_sim.plant.core import PlantCore

from numba import njit

__all__ = ['OfflineRun', 'run_offline']

Array = NDArray[np.float64]
_ROWS = len(kernels.OUT_ROWS)           # the outputs' rows of the drive's array; readings follow
_READ_L, _READ_V = _ROWS, _ROWS + 1


class _PlantKernel(NamedTuple):
    """The plant core's drive-step arguments after the command (PlantCore.kernel_arrays)."""

    x: Array                        # state (12,), advanced in place
    h_s: float                      # integration step [s]
    substeps: int
    legs: Array                     # leg table
    constants: Array
    workspace: Array
    drive: Array                    # drive constants
    drive_state: Array


class _Recording(NamedTuple):
    """Where the compiled loop writes each step's row (OfflineRun's arrays)."""

    time_s: Array                   # (N,) [s]
    state: Array                    # (N, 12)
    applied_a: Array                # (N, 6) [A]
    readings: Array                 # (N, 3, 6)


@njit(cache=True, nogil=True, error_model='numpy')
def _block(i0: int, n: int, k0: int, dt: float, P: Array, V: Array, A: Array,
           monitor_every: int, ctrl: Kernel, plant: _PlantKernel, out: Array, soft: bool,
           t_model: Array, rec: _Recording) -> Tuple[int, int, int]:
    """Step demands ``i0 .. i0 + n - 1``; return ``(steps done, event bits, plant status)``.

    ``ctrl``: the controller's kernel (:attr:`Controller.kernel`); ``plant``: the plant
    core's (:meth:`PlantCore.kernel_arrays`); ``out``:
    the drive's output array, the readings in its last rows; ``t_model``: the plant model's
    time. Stops after the controller step of a step with events (that step's plant step not
    taken) or at a failed plant step (not recorded).
    """
    total = ctrl.output[0].total_a
    x, ds = plant.x, plant.drive_state
    applied = drive_kernel.state_record(ds).applied_a
    for i in range(i0, i0 + n):
        k = k0 + i - i0
        monitor = monitor_every > 0 and k % monitor_every == 0
        # the encoders' zero offsets are subtracted in the step, as Controller.step_arrays has it
        ev = compiled_step(k * dt, P[i], V[i], A[i], out[_READ_L], out[_READ_V], True, True,
                           monitor, ctrl.legs, ctrl.constants, ctrl.config, ctrl.state,
                           ctrl.output, ctrl.scratch)
        if ev != 0:
            return i - i0, ev, 0
        status = drive_kernel.plant_drive_step(x, total, plant.h_s, plant.substeps, plant.legs,
                                               plant.constants, plant.workspace, plant.drive,
                                               ds, out, True, True, soft)
        if status != 0:
            return i - i0, 0, status
        t_model[0] += dt                  # PlantCore._integrate: t += dt per step
        rec.time_s[i] = t_model[0]
        for j in range(12):
            rec.state[i, j] = x[j]
        for j in range(6):
            rec.applied_a[i, j] = applied[j]
            rec.readings[i, 0, j] = out[_ROWS, j]
            rec.readings[i, 1, j] = out[_ROWS + 1, j]
            rec.readings[i, 2, j] = out[_ROWS + 2, j]
    return n, 0, 0


# Called through an Any: mypy types a numba dispatcher's call without its parameters.
_run_block: Any = _block


@dataclass(frozen=True)
class OfflineRun:
    """What an offline run recorded, one row per step (``N`` steps).

    Attributes
    ----------
    time_s : ndarray (N,)
        Time at the end of each step [s].
    state : ndarray (N, 12)
        The plant's true state after each step: pose (x, y, z [m], roll, pitch, yaw [rad]),
        twist (linear [m/s], angular [rad/s], world frame).
    applied_a : ndarray (N, 6)
        Currents the drive applied over each step [A] (after its soft limits).
    readings : ndarray (N, 3, 6)
        The sensors after each step: length [m], velocity [m/s], load cell force [N].
    events : list of (int, tuple of str)
        The controller's events: step index and texts.
    """

    time_s: Array
    state: Array
    applied_a: Array
    readings: Array
    events: List[Tuple[int, Tuple[str, ...]]]


def _check_inputs(plant: PlantCore, controller: Controller, P: Array, V: Array, A: Array,
                  monitor_every: int) -> None:
    """Raise the ValueError of :func:`run_offline` for what it cannot run."""
    if P.ndim != 2 or P.shape[1] != 6 or V.shape != P.shape or A.shape != P.shape:
        raise ValueError(f'run_offline: pose, twist, accel must be (N, 6) arrays of one N, got '
                         f'{P.shape}, {V.shape}, {A.shape}')
    if int(monitor_every) != monitor_every or monitor_every < 0:
        raise ValueError(f'run_offline: monitor_every must be an int >= 0, got '
                         f'{monitor_every!r}')
    noise = plant.sensor
    if noise.length_noise_m or noise.velocity_noise_m_s or noise.force_noise_n:
        raise ValueError('run_offline: sensor noise is drawn by the plant core in Python; '
                         'step PlantCore.step (or an engine) for a noisy run')


def _plant_step_in_python(plant: PlantCore, controller: Controller, i: int, out: Array,
                          rec: _Recording) -> None:
    """Step the plant core from Python with the controller's last command; record row ``i``.

    Raises the plant core's error if the step fails.
    """
    m = plant.step(controller.last_total_a)
    out[_ROWS], out[_ROWS + 1], out[_ROWS + 2] = m.length_m, m.velocity_m_s, m.force_n
    rec.state[i] = plant.model.state_vector
    rec.applied_a[i] = plant.applied_currents_a
    rec.readings[i] = (m.length_m, m.velocity_m_s, m.force_n)
    rec.time_s[i] = plant.model.current_time_s


def run_offline(plant: PlantCore, controller: Controller, pose: Array, twist: Array,
                accel: Array, monitor_every: int = 0) -> OfflineRun:
    """Run the closed loop over the demands, compiled: one recorded row per step.

    Parameters
    ----------
    plant : PlantCore
        Stepped from its current state (step index ``k0``: the first demand is for time
        ``k0 dt``); no sensor noise.
    controller : Controller
        Any feedforward model but ``exact``.
    pose, twist, accel : ndarray (N, 6)
        Demands per step [m, rad], [m/s, rad/s], [m/s^2, rad/s^2] (e.g. one
        ``Profile.sample`` of the block's times).
    monitor_every : int
        The controller computes its estimate's condition number every this many steps
        (``step % monitor_every == 0``; 0: never), as ``step_arrays(monitor=...)``.

    Returns
    -------
    OfflineRun

    Raises
    ------
    ValueError
        Demands of the wrong shape, sensor noise, the ``exact`` feedforward, a rejected
        command (the plant core's message).
    """
    P, V, A = (np.ascontiguousarray(a, dtype=float) for a in (pose, twist, accel))
    _check_inputs(plant, controller, P, V, A, monitor_every)
    n = P.shape[0]
    kernel = controller.kernel
    plant_kernel = _PlantKernel(*plant.kernel_arrays())
    model = plant.model
    out = np.empty((drive_kernel.DRIVE_OUT_ROWS, 6))
    meas = plant.measurement
    out[_ROWS], out[_ROWS + 1], out[_ROWS + 2] = meas.length_m, meas.velocity_m_s, meas.force_n
    rec = _Recording(np.empty(n), np.empty((n, 12)), np.empty((n, 6)), np.empty((n, 3, 6)))
    events: List[Tuple[int, Tuple[str, ...]]] = []
    soft, dt = plant.safety.soft_limits.enabled, plant.dt_s
    t_model = np.array([model.current_time_s])
    i = 0
    while i < n:
        k0 = plant.step_index
        done, ev, status = _run_block(i, n - i, k0, dt, P, V, A, int(monitor_every), kernel,
                                      plant_kernel, out, soft, t_model, rec)
        if done:                  # leave the core as that many PlantCore.step calls would
            plant.after_compiled_steps(done, out, float(t_model[0]))
        i += done
        if i == n:
            break
        k = plant.step_index
        if ev:          # the events' texts (or error) in Python, this step's plant step too
            texts = controller.step_events(ev, k * dt, P[i], V[i], A[i])
            events.append((i, texts))
        _plant_step_in_python(plant, controller, i, out, rec)
        t_model[0] = model.current_time_s
        i += 1
    return OfflineRun(time_s=rec.time_s, state=rec.state, applied_a=rec.applied_a,
                      readings=rec.readings, events=events)
