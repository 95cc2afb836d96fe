"""Feedforward in one call: IK, axial forces and motor currents, one sample or a batch.

What a 1 kHz controller needs per step, ``inverse_kinematics`` + ``inverse_dynamics`` +
``motor_current`` (eqs 15-37), computed by the same kernels compiled
(:mod:`stewart_model.kernels`) instead of through three interpreted calls: a few
microseconds instead of ~0.2 ms. A batch (N, 6) runs the same compiled single-sample code in
a compiled loop over the samples (about 1.2 us per sample for ``enhanced``), split into
contiguous chunks on several threads (``threads``; each sample bit for bit as with one
thread, :mod:`stewart_model._threads`); the numpy batch path of the three public calls is
the second path it is held to (``test/model/test_feedforward.py``, to rounding; ``exact``:
to its fixed-point tolerance).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import FRICTION_MAX_ITERATIONS, MODELS
from .errors import ConvergenceError, InvalidInputError, SingularConfigurationError
from .geometry import Platform
from .kinematics import check_accel_range, check_pose_range, check_twist_range
from . import _threads

__all__ = ['Feedforward', 'FEEDFORWARD_MODELS', 'feedforward']

Array = NDArray[np.float64]

#: ``none`` (kinematics only, zero force and current) and the inverse-dynamics models.
FEEDFORWARD_MODELS = ('none',) + tuple(MODELS)

#: Fewest samples a batch splits over threads when ``threads`` is None (below it the hand-over
#: to the pool costs more than a second thread saves; measured in docs/PERFORMANCE.md).
MIN_SAMPLES_PER_THREADED_BATCH = 4096


@dataclass(frozen=True, eq=False)
class Feedforward:
    """Demanded leg motion, forces and currents (SI).

    ``S`` is ``()`` for one sample and ``(N,)`` for a batch.

    Attributes
    ----------
    lengths_m, length_rates_m_s, length_accels_m_s2 : ndarray S + (6,)
        Actuated leg lengths [m], rates [m/s] and accelerations [m/s^2].
    leg_spin_accels_rad_s2 : ndarray S + (6,)
        Angular acceleration of each lower leg about its axis [rad/s^2] (eq 36).
    jacobian : ndarray S + (6, 6)
        Leg Jacobian, rows ``[n_i, r_i x n_i]`` (``l' = J twist``).
    jacobian_condition : float, or ndarray (N,) for a batch
        Its 2-norm condition number (inf if singular; NaN if not asked for).
    axial_force_n : ndarray S + (6,)
        Axial force of each screw on its nut [N] (zero for ``none``).
    current_a : ndarray S + (6,)
        Motor current for that force and motion [A], not limited (zero for ``none``).
    model : str
    """

    lengths_m: Array
    length_rates_m_s: Array
    length_accels_m_s2: Array
    leg_spin_accels_rad_s2: Array
    jacobian: Array
    jacobian_condition: Union[float, Array]
    axial_force_n: Array
    current_a: Array
    model: str


_CONSTANTS: 'weakref.WeakKeyDictionary[Platform, Tuple[Array, Array]]' = (
    weakref.WeakKeyDictionary())


def _constants(platform: Platform) -> Tuple[Array, Array]:
    """Leg table and packed platform (``kernels.pack_platform``) of ``platform``."""
    c = _CONSTANTS.get(platform)
    if c is None:
        from . import kernels
        c = _CONSTANTS[platform] = (kernels.leg_table(platform), kernels.pack_platform(platform))
    return c


def _vec6(x: ArrayLike, name: str) -> Array:
    # A fresh writable copy: the compiled function has one signature (a read-only or strided
    # array would make numba compile another one, seconds, in the caller's process).
    a = np.array(x, dtype=float)
    # One float sum finds NaN/inf (it overflows only for finite values the range checks
    # refuse by name, so then the exact test decides).
    if a.shape != (6,) or not (math.isfinite(sum(a.tolist())) or np.isfinite(a).all()):
        raise InvalidInputError(f'{name}: expected 6 finite values, got {x!r}.')
    return a


def _batch6(x: ArrayLike, name: str, n: int) -> Array:
    a = np.ascontiguousarray(x, dtype=float)
    if a.shape != (n, 6) or not np.all(np.isfinite(a)):
        where = '' if a.shape != (n, 6) else (
            f'; first bad sample {int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])}')
        raise InvalidInputError(f'{name}: expected ({n}, 6) finite values like pose, got '
                                f'shape {a.shape}{where}.')
    return a


def _check_ranges(P: Array, V: Array, A: Array) -> None:
    """Refuse positions, twists and accelerations beyond what the model accepts (by name)."""
    check_pose_range(P)
    check_twist_range(V)
    check_accel_range(A)


def feedforward(platform: Platform, pose: ArrayLike, twist: ArrayLike, accel: ArrayLike,
                model: str = 'enhanced', condition: bool = True,
                threads: Optional[int] = None) -> Feedforward:
    """Leg kinematics, axial forces and motor currents for demanded samples.

    Parameters
    ----------
    platform : Platform
    pose, twist, accel : array_like, shape (6,) or (N, 6)
        Demanded ``(x, y, z, roll, pitch, yaw)`` [m, rad] (``z`` heave from ``z_p0``),
        world twist [m/s, rad/s] and acceleration [m/s^2, rad/s^2].
    model : {'none', 'rigid', 'enhanced', 'enhanced_paper', 'exact'}
    condition : bool
        Compute the Jacobian condition number (about as much work as ``enhanced``);
        ``False``: NaN.
    threads : int >= 1, optional
        A batch (N, 6): the samples split into that many contiguous chunks run at once (each
        sample's result bit for bit the same whatever the number). None: the CPUs this
        process may use (``os.sched_getaffinity``), but one thread below
        :data:`MIN_SAMPLES_PER_THREADED_BATCH` samples. One sample: ignored (checked).

    Returns
    -------
    Feedforward

    Raises
    ------
    InvalidInputError
        Unknown model, bad shape or non-finite input, a position, twist or acceleration
        beyond the model's range (``kinematics.MAX_*``), ``threads`` not None or an int >= 1.
    SingularConfigurationError
        A 6x6 system of the model is singular at a pose.
    ConvergenceError
        ``exact``: the friction fixed point did not converge.
    """
    if model not in FEEDFORWARD_MODELS:
        raise InvalidInputError(f'model: {model!r} is not one of {FEEDFORWARD_MODELS}.')
    threads = _threads.check_threads(threads, 'threads', InvalidInputError)
    from . import kernels
    legs, consts = _constants(platform)
    if np.ndim(pose) != 1 or model == 'exact':
        return _batch(platform, pose, twist, accel, model, condition, threads)
    P, V, A = _vec6(pose, 'pose'), _vec6(twist, 'twist'), _vec6(accel, 'accel')
    _check_ranges(P, V, A)
    code = kernels.COMPILED_MODELS.index(model)
    lengths, rates, accels, spin, J, cond, force, current, ok = kernels.feedforward(
        P, V, A, legs, consts, code)
    if not ok:
        raise SingularConfigurationError(
            f'feedforward ({model}): the 6x6 system is singular at pose {P.tolist()}.')
    return Feedforward(lengths_m=lengths, length_rates_m_s=rates, length_accels_m_s2=accels,
                       leg_spin_accels_rad_s2=spin, jacobian=J,
                       jacobian_condition=float(cond) if condition else float('nan'),
                       axial_force_n=force, current_a=current, model=model)


def _batch(platform: Platform, pose: ArrayLike, twist: ArrayLike, accel: ArrayLike,
           model: str, condition: bool, threads: Optional[int] = None) -> Feedforward:
    """:func:`feedforward` of (N, 6) samples (or one sample of ``exact``), compiled loop.

    The samples in the contiguous chunks of :func:`._threads.plan`, each a call of the
    compiled loop on its range (its own scratch arrays), run on the threads at once; the
    failures summed, the first failed sample the first nonzero status of the whole batch (as
    with one call).
    """
    from . import kernels
    legs, consts = _constants(platform)
    single = np.ndim(pose) == 1
    if single:                    # one sample, checked on floats, as a batch of one
        p, v, a = _vec6(pose, 'pose'), _vec6(twist, 'twist'), _vec6(accel, 'accel')
        _check_ranges(p, v, a)
        P, V, A = p[None], v[None], a[None]
        n = 1
    else:
        P0 = np.asarray(pose, dtype=float)
        if P0.ndim != 2:
            raise InvalidInputError(f'pose: expected shape (6,) or (N, 6), got {P0.shape}.')
        n = P0.shape[0]
        P, V, A = _batch6(P0, 'pose', n), _batch6(twist, 'twist', n), _batch6(accel, 'accel', n)
        _check_ranges(P, V, A)
    rows = np.empty((6, n, 6))
    J = np.empty((n, 6, 6))
    cond = np.empty(n)
    status = np.zeros(n, dtype=np.int64)
    code = kernels.BATCH_MODELS.index(model)

    def chunk(j: int, start: int, stop: int) -> int:
        return int(kernels.feedforward_batch(P, V, A, legs, consts, code,
                                               condition, rows, J, cond, status, start, stop))

    workers, bounds = _threads.plan(threads, n, MIN_SAMPLES_PER_THREADED_BATCH)
    bad = sum(_threads.run_chunks(chunk, bounds, workers))
    if bad:
        k = int(np.flatnonzero(status)[0])
        if status[k] == kernels.ID_NOT_CONVERGED:
            raise ConvergenceError(
                f'feedforward (exact): friction fixed point did not converge in '
                f'{FRICTION_MAX_ITERATIONS} iterations for {bad} of {n} samples; first: '
                f'sample {k}, pose {P[k].tolist()}.')
        raise SingularConfigurationError(
            f'feedforward ({model}): the 6x6 system is singular for {bad} of {n} samples; '
            f'first: sample {k}, pose {P[k].tolist()}.')
    if single:
        return Feedforward(lengths_m=rows[0, 0], length_rates_m_s=rows[1, 0],
                           length_accels_m_s2=rows[2, 0], leg_spin_accels_rad_s2=rows[3, 0],
                           jacobian=J[0], jacobian_condition=float(cond[0]),
                           axial_force_n=rows[4, 0], current_a=rows[5, 0], model=model)
    return Feedforward(lengths_m=rows[0], length_rates_m_s=rows[1], length_accels_m_s2=rows[2],
                       leg_spin_accels_rad_s2=rows[3], jacobian=J, jacobian_condition=cond,
                       axial_force_n=rows[4], current_a=rows[5], model=model)
