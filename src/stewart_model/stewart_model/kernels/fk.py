"""The forward kinematics' Newton iteration (the controller's pose estimate), one sample."""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np
from numpy.typing import NDArray

from .algebra import _lu6, _lu_solve6, _max_abs
from .layout import FK_MATRICES, _FK_NOT_CONVERGED, _FK_OK, _FK_SINGULAR, FK_VECTORS
from .legs import (_euler_rate_entries, _geometry_row, _jacobian_rows, _length_leg, _put6,
                   _rotation_entries)
from .options import _JIT, _JIT_INLINE, njit

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

@njit(**_JIT)
def _jacobian_lengths_into(P: Array, legs: Array, zh: float, J: Array, lengths: Array
                           ) -> None:
    """Leg Jacobian (6, 6) rows ``[n, r x n]`` and lengths (6,) at pose ``P`` (6,)."""
    R = _rotation_entries(P[3], P[4], P[5])
    for i in range(6):
        lg = _length_leg(R, P[0], P[1], P[2] + zh, _geometry_row(legs, i), math.sqrt)
        _put6(J, i, _jacobian_rows(lg))
        lengths[i] = lg[6]


@njit(**_JIT)
def _jacobian_and_lengths(P: Array, legs: Array, zh: float) -> Tuple[Array, Array]:
    """Leg Jacobian (6, 6) rows ``[n, r x n]`` and lengths (6,) at pose ``P`` (6,)."""
    J = np.empty((6, 6))
    lengths = np.empty(6)
    _jacobian_lengths_into(P, legs, zh, J, lengths)
    return J, lengths


@njit(**_JIT)
def _fk_newton(L: Array, P0: Array, legs: Array, zh: float, tol_m: float, max_iterations: int,
               max_step_m: float, max_step_rad: float
               ) -> Tuple[Array, Array, int, float, int]:
    """Run the Newton-Raphson of ``forward_kinematics._forward_one``.

    Returns ``(pose, J, iterations, residual, status)``: :func:`_fk_newton_into` with
    scratch arrays of its own.
    """
    vec = np.empty((FK_VECTORS, 6))
    mat = np.empty((FK_MATRICES, 6, 6))
    it_done, residual, code = _fk_newton_into(L, P0, legs, zh, tol_m, max_iterations,
                                              max_step_m, max_step_rad, vec, mat)
    return vec[0], mat[0], it_done, residual, code


@njit(**_JIT_INLINE)
def _residual_at(P: Array, L: Array, legs: Array, zh: float, J: Array, lt: Array,
                 f: Array) -> float:
    """Leg Jacobian ``J`` and residual ``f = l(P) - L`` at pose ``P``; returns ``max |f|``."""
    _jacobian_lengths_into(P, legs, zh, J, lt)
    for i in range(6):
        f[i] = lt[i] - L[i]
    return _max_abs(f, 0, 6)


@njit(**_JIT_INLINE)
def _newton_step(P: Array, J: Array, f: Array, Jp: Array, piv: Array, step: Array,
                 max_step_m: float, max_step_rad: float) -> bool:
    """Solve ``J(P) dP = -f`` in pose-rate coordinates for a limited step; False if singular.

    ``J[:, 3:] E(rpy)``, ``E = [Rz Ry e_x, Rz e_y, e_z]``; the step scaled so that its
    translation is at most ``max_step_m`` and its rotation at most ``max_step_rad``.
    """
    e00, e10, e20, e01, e11 = _euler_rate_entries(P[4], P[5], math.cos, math.sin)
    for i in range(6):
        a, b, c = J[i, 3], J[i, 4], J[i, 5]
        Jp[i, 0], Jp[i, 1], Jp[i, 2] = J[i, 0], J[i, 1], J[i, 2]
        Jp[i, 3] = a * e00 + b * e10 + c * e20
        Jp[i, 4] = a * e01 + b * e11
        Jp[i, 5] = c
        step[i] = -f[i]
    if not _lu6(Jp, piv):
        return False
    _lu_solve6(Jp, piv, step)
    scale = min(1.0, min(max_step_m / max(_max_abs(step, 0, 3), 1e-300),
                         max_step_rad / max(_max_abs(step, 3, 6), 1e-300)))
    for i in range(6):
        step[i] = step[i] * scale
    return True


@njit(**_JIT_INLINE)
def _backtrack(P: Array, step: Array, trial: Array, L: Array, legs: Array, zh: float,
               Jt: Array, lt: Array, f_try: Array, res: float, tol_m: float) -> float:
    """Try ``P + step``, halving the step up to 8 times while the residual does not drop.

    The trial pose in ``trial``, its Jacobian in ``Jt`` and residual in ``f_try``; returns its
    ``max |f|``.
    """
    for i in range(6):
        trial[i] = P[i] + step[i]
    res_try = _residual_at(trial, L, legs, zh, Jt, lt, f_try)
    for _ in range(8):
        if res_try < res or not res_try > tol_m:
            break
        for i in range(6):
            step[i] = step[i] * 0.5
            trial[i] = P[i] + step[i]
        res_try = _residual_at(trial, L, legs, zh, Jt, lt, f_try)
    return res_try


@njit(**_JIT)
def _fk_newton_into(L: Array, P0: Array, legs: Array, zh: float, tol_m: float,
                    max_iterations: int, max_step_m: float, max_step_rad: float, vec: Array,
                    mat: Array) -> Tuple[int, float, int]:
    """Run the Newton-Raphson of ``forward_kinematics._forward_one`` in the caller's scratch.

    ``vec`` (:data:`FK_VECTORS`, 6) and ``mat`` (:data:`FK_MATRICES`, 6, 6); the pose ends in
    ``vec[0]``, the leg Jacobian at it in ``mat[0]``. Returns ``(iterations, residual,
    status)``; the same step limiting, backtracking and stall detection (the operations
    those of the array expressions they replace, in the same order: the same numbers). A
    1 kHz caller passes scratch it owns, so the step allocates nothing.
    """
    P, f, step, trial, lt, f_try, piv = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], vec[6]
    J, Jp, Jt = mat[0], mat[1], mat[2]
    for i in range(6):
        P[i] = P0[i]
    res = _residual_at(P, L, legs, zh, J, lt, f)
    residual, it_done = res, 0
    if not res > tol_m:
        return it_done, residual, _FK_OK
    for it in range(1, max_iterations + 1):
        if not _newton_step(P, J, f, Jp, piv, step, max_step_m, max_step_rad):
            return it_done, residual, _FK_SINGULAR
        res_try = _backtrack(P, step, trial, L, legs, zh, Jt, lt, f_try, res, tol_m)
        for i in range(6):                      # P, J = trial, Jt
            P[i] = trial[i]
            for j in range(6):
                J[i, j] = Jt[i, j]
        it_done, residual = it, res_try
        if res_try <= tol_m:
            return it_done, residual, _FK_OK
        if not res_try < res:                   # cannot reduce the residual: no solution
            return it_done, residual, _FK_NOT_CONVERGED
        for i in range(6):
            f[i] = f_try[i]
        res = res_try
    return it_done, residual, _FK_NOT_CONVERGED


def fk_newton(lengths_m: Array, initial_pose: Array, legs: Array, neutral_height_m: float,
              tol_m: float, max_iterations: int, max_step_m: float, max_step_rad: float
              ) -> Tuple[Array, Array, int, float, int]:
    """Compiled forward-kinematics iteration for one sample (see :func:`_fk_newton`)."""
    return _fk_newton(lengths_m, initial_pose, legs, neutral_height_m, tol_m,
                      int(max_iterations), max_step_m, max_step_rad)
