"""Forward kinematics: platform pose from the six actuated leg lengths.

Newton-Raphson on ``f(pose) = l_a(pose) - lengths`` with the analytic Jacobian.
The leg Jacobian ``J`` maps the world twist to ``l_a'``; the pose derivative is
``d l_a / d pose = J diag(I_3, E(rpy))`` with ``E`` the Euler-rate map of
:mod:`stewart_model.rotations`. Steps are limited (``max_step_m``,
``max_step_rad``) and halved while they do not reduce the residual, so the
iteration is robust from the neutral pose anywhere in the workspace; a warm start
(the previous solution at 1 kHz) converges in 1-3 iterations.

Failure is explicit. Each sample gets a status code (:data:`FK_OK`,
:data:`FK_NOT_CONVERGED`, :data:`FK_SINGULAR`, :data:`FK_INVALID_INPUT`,
:data:`FK_OUTSIDE_STROKE`); with ``raise_on_failure`` the first failure raises
:class:`~stewart_model.errors.ConvergenceError`,
:class:`~stewart_model.errors.SingularConfigurationError`,
:class:`~stewart_model.errors.InvalidInputError` or
:class:`~stewart_model.errors.StrokeLimitError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

# The status codes live below this module and the kernels that return them.
from .codes import FK_INVALID_INPUT, FK_NOT_CONVERGED, FK_OK, FK_OUTSIDE_STROKE, FK_SINGULAR
from .errors import (ConvergenceError, InvalidInputError, SingularConfigurationError,
                     StrokeLimitError)
from .geometry import Platform

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    'FKResult',
    'forward_kinematics',
    'SINGULAR_CONDITION_THRESHOLD',
    'FK_OK',
    'FK_NOT_CONVERGED',
    'FK_SINGULAR',
    'FK_INVALID_INPUT',
    'FK_OUTSIDE_STROKE',
]

#: Condition number of the leg Jacobian above which a solution is declared singular.
SINGULAR_CONDITION_THRESHOLD = 1.0e6

_STATUS_TEXT = {FK_OK: 'converged', FK_NOT_CONVERGED: 'did not converge',
                FK_SINGULAR: 'singular configuration', FK_INVALID_INPUT: 'non-finite input',
                FK_OUTSIDE_STROKE: 'lengths outside the stroke'}


@dataclass(frozen=True, eq=False)
class FKResult:
    """Result of :func:`forward_kinematics`; leading shape ``S`` of the input lengths.

    Attributes
    ----------
    pose : ndarray, S + (6,)
        Solved pose ``(x, y, z, roll, pitch, yaw)`` [m, rad] (last iterate on failure).
    iterations : ndarray of int, S
        Newton iterations used.
    residual_m : ndarray, S
        ``max_i |l_a,i(pose) - lengths_i|`` [m].
    converged : ndarray of bool, S
        True where the status is :data:`FK_OK`.
    jacobian_condition : ndarray, S
        Condition number of the leg Jacobian at ``pose``.
    status : ndarray of int, S
        Status code per sample (``FK_*`` constants).
    message : str
        Human-readable summary (names the first failing sample).
    """

    pose: NDArray[np.float64]
    iterations: NDArray[np.int64]
    residual_m: NDArray[np.float64]
    converged: NDArray[np.bool_]
    jacobian_condition: NDArray[np.float64]
    status: NDArray[np.int64]
    message: str


def forward_kinematics(platform: Platform, lengths_m: ArrayLike,
                       initial_pose: Optional[ArrayLike] = None, tol_m: float = 1e-12,
                       max_iterations: int = 30, raise_on_failure: bool = True,
                       check_stroke: bool = True, max_step_m: float = 0.1,
                       max_step_rad: float = 0.2) -> FKResult:
    """Solve the platform pose for given actuated leg lengths (Newton-Raphson).

    Parameters
    ----------
    platform : Platform
    lengths_m : array_like, shape (6,) or (..., 6)
        Actuated lengths ``l_a`` [m].
    initial_pose : array_like, shape (6,) or matching, optional
        Warm start; default the neutral pose.
    tol_m : float
        Convergence tolerance on ``max |l_a(pose) - lengths|`` [m].
    max_iterations : int
        Newton iterations before giving up.
    raise_on_failure : bool
        Raise on the first failing sample (default) instead of flagging it.
    check_stroke : bool
        Reject lengths outside ``[min_length_m, max_length_m]`` before solving.
    max_step_m, max_step_rad : float
        Largest translation / rotation change per iteration [m, rad].

    Returns
    -------
    FKResult

    Raises
    ------
    InvalidInputError
        Bad shape, or non-finite lengths or initial pose (when raising).
    StrokeLimitError
        A length is outside the stroke (``check_stroke``; when raising).
    ConvergenceError
        No convergence within ``max_iterations`` (e.g. non-assemblable lengths).
    SingularConfigurationError
        Jacobian singular, or condition number above
        :data:`SINGULAR_CONDITION_THRESHOLD` at the solution.

    Notes
    -----
    Inverse of eq 24. Newton step ``dpose = -(J diag(I, E))^{-1} f``. Every sample runs
    the compiled iteration of :func:`stewart_model.kernels.fk_newton` (the one the
    controller's estimate runs), a batch in a compiled loop over its samples.
    """
    L = np.asarray(lengths_m, dtype=float)
    if L.ndim == 0 or L.shape[-1] != 6:
        raise InvalidInputError(f'lengths_m: expected shape (..., 6), got {L.shape}.')
    if L.ndim == 1 and (initial_pose is None or np.ndim(initial_pose) == 1):
        return _forward_one(platform, L, initial_pose, tol_m, max_iterations, raise_on_failure,
                            check_stroke, max_step_m, max_step_rad)
    return _forward_batch(platform, L, initial_pose, tol_m, max_iterations, raise_on_failure,
                          check_stroke, max_step_m, max_step_rad)


def _forward_batch(platform: Platform, L: NDArray[np.float64],
                   initial_pose: Optional[ArrayLike], tol_m: float, max_iterations: int,
                   raise_on_failure: bool, check_stroke: bool, max_step_m: float,
                   max_step_rad: float) -> FKResult:
    """:func:`forward_kinematics` of lengths (..., 6): a compiled loop over the samples."""
    lead = L.shape[:-1]
    L = L.reshape(-1, 6)
    N = L.shape[0]
    P, status = _batch_start(platform, L, initial_pose, check_stroke)
    iters, residual, cond = _solve_batch(platform, L, P, status, tol_m, max_iterations,
                                         max_step_m, max_step_rad)
    status[(status == FK_OK) & ~(cond <= SINGULAR_CONDITION_THRESHOLD)] = FK_SINGULAR

    failed = np.flatnonzero(status != FK_OK)
    if failed.size:
        k = int(failed[0])
        msg = _outcome_message(platform, failed.size, N, k, int(status[k]), L[k],
                               float(residual[k]), int(iters[k]), float(cond[k]), tol_m,
                               raise_on_failure)
    else:
        msg = _outcome_message(platform, 0, N, 0, FK_OK, L[0], float(residual.max()),
                               int(iters.max()), math.nan, tol_m, raise_on_failure)

    def sh(a):
        return a.reshape(lead + a.shape[1:])

    return FKResult(pose=sh(P), iterations=sh(iters), residual_m=sh(residual),
                    converged=sh(status == FK_OK), jacobian_condition=sh(cond),
                    status=sh(status), message=msg)


def _batch_start(platform: Platform, L: NDArray[np.float64], initial_pose: Optional[ArrayLike],
                 check_stroke: bool) -> Tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Start poses (N, 6) and the status of the samples refused before the iteration.

    :data:`FK_INVALID_INPUT` for non-finite lengths or start poses (their pose zeroed),
    :data:`FK_OUTSIDE_STROKE` (with ``check_stroke``) for lengths outside the stroke.
    """
    N = L.shape[0]
    if initial_pose is None:
        P = np.zeros((N, 6))
    else:
        P0 = np.asarray(initial_pose, dtype=float)
        if P0.ndim == 0 or P0.shape[-1] != 6:
            raise InvalidInputError(f'initial_pose: expected shape (..., 6), got {P0.shape}.')
        P = np.broadcast_to(P0.reshape(-1, 6), (N, 6)).copy()
    status = np.zeros(N, dtype=np.int64)
    bad_in = ~np.isfinite(L).all(axis=-1) | ~np.isfinite(P).all(axis=-1)
    status[bad_in] = FK_INVALID_INPUT
    P[bad_in] = 0.0
    if check_stroke:
        with np.errstate(invalid='ignore'):
            out = ((L < platform.min_length_m) | (L > platform.max_length_m)).any(axis=-1)
        status[out & ~bad_in] = FK_OUTSIDE_STROKE
    return P, status


_FAILURE_ERRORS = {FK_NOT_CONVERGED: ConvergenceError, FK_SINGULAR: SingularConfigurationError,
                   FK_INVALID_INPUT: InvalidInputError, FK_OUTSIDE_STROKE: StrokeLimitError}


def _outcome_message(platform: Platform, n_failed: int, n: int, k: int, code: int, lengths: Array,
                     residual: float, iterations: int, cond: float, tol_m: float,
                     raise_on_failure: bool) -> str:
    """Build the result message of a solve, raising the failure's error when asked.

    ``k``: the first failed sample, or for success the largest residual and iteration
    count. One builder for the single-sample and the batch path.
    """
    if n_failed == 0:
        return (f'forward kinematics converged for all {n} samples '
                f'(max residual {residual:.3g} m, max {iterations} iterations).')
    msg = (f'forward kinematics failed for {n_failed} of {n} samples; first: sample {k} '
           f'({_STATUS_TEXT[code]}): lengths {lengths.tolist()} m, residual '
           f'{residual:.3g} m after {iterations} iterations (tol {tol_m:.3g} m), '
           f'Jacobian condition {cond:.3g} (threshold {SINGULAR_CONDITION_THRESHOLD:.3g}), '
           f'stroke [{platform.min_length_m:.6g}, {platform.max_length_m:.6g}] m.')
    if raise_on_failure:
        raise _FAILURE_ERRORS[code](msg)
    return msg


def _solve_batch(platform: Platform, L: Array, P: Array, status: IntArray, tol_m: float,
                 max_iterations: int, max_step_m: float, max_step_rad: float
                 ) -> Tuple[IntArray, Array, Array]:
    """Run Newton on the samples still ``FK_OK`` in ``status`` (updated in place, as ``P``).

    The compiled iteration (also the controller's estimate) in a compiled loop over the
    samples. Returns iterations, residuals [m] and condition numbers.
    """
    N = L.shape[0]
    iters = np.zeros(N, dtype=np.int64)
    residual = np.full(N, np.inf)
    cond = np.full(N, np.nan)
    active = np.flatnonzero(status == FK_OK)
    if active.size:
        from . import kernels               # numba: imported (and loaded) when first used
        n = active.size
        Pa, Ja, ita = np.empty((n, 6)), np.empty((n, 6, 6)), np.empty(n, dtype=np.int64)
        ra, ca, conda = np.empty(n), np.empty(n, dtype=np.int64), np.empty(n)
        kernels.fk_batch(np.ascontiguousarray(L[active]), np.ascontiguousarray(P[active]),
                           kernels.leg_table(platform), platform.neutral_height_m, tol_m,
                           max_iterations, max_step_m, max_step_rad, Pa, Ja, ita, ra, ca, conda)
        P[active], iters[active] = Pa, ita
        residual[active], status[active], cond[active] = ra, ca, conda
    return iters, residual, cond


def _finish(platform: Platform, L: Array, P: Array, it: int, residual: float, J: Array,
            code: int, tol_m: float, raise_on_failure: bool) -> FKResult:
    """Condition check, message and result of one sample (as the batch path does)."""
    cond = math.nan
    if np.isfinite(J).all():
        from . import kernels
        cond = kernels.condition6(J)
    if code == FK_OK and not cond <= SINGULAR_CONDITION_THRESHOLD:
        code = FK_SINGULAR
    msg = _outcome_message(platform, int(code != FK_OK), 1, 0, code, L, residual, it, cond,
                           tol_m, raise_on_failure)
    return FKResult(pose=P, iterations=np.array(it, dtype=np.int64),
                    residual_m=np.array(residual), converged=np.array(code == FK_OK),
                    jacobian_condition=np.array(cond), status=np.array(code, dtype=np.int64),
                    message=msg)


def _forward_one(platform: Platform, L: Array, initial_pose: Optional[ArrayLike], tol_m: float,
                 max_iterations: int, raise_on_failure: bool, check_stroke: bool,
                 max_step_m: float, max_step_rad: float) -> FKResult:
    """Solve :func:`forward_kinematics` for one sample (6,).

    The same compiled iteration as a batch sample (:func:`stewart_model.kernels.fk_newton`),
    the bookkeeping on scalars; a test holds the two to the same bits.
    """
    P = np.zeros(6) if initial_pose is None else np.array(initial_pose, dtype=float)
    if P.shape != (6,):
        raise InvalidInputError(f'initial_pose: expected shape (..., 6), got {P.shape}.')
    J = np.full((6, 6), np.nan)
    finite_l = bool(np.isfinite(L).all())
    if not (finite_l and np.isfinite(P).all()):
        return _finish(platform, L, np.zeros(6), 0, math.inf, J, FK_INVALID_INPUT, tol_m,
                       raise_on_failure)
    if check_stroke and ((L < platform.min_length_m) | (L > platform.max_length_m)).any():
        return _finish(platform, L, P, 0, math.inf, J, FK_OUTSIDE_STROKE, tol_m,
                       raise_on_failure)
    from . import kernels                   # numba: imported (and loaded) when first used
    legs = kernels.leg_table(platform)
    P, J, it_done, residual, code = kernels.fk_newton(
        np.array(L, dtype=float), P, legs, platform.neutral_height_m, tol_m,
        max_iterations, max_step_m, max_step_rad)
    return _finish(platform, L, P, it_done, residual, J, code, tol_m, raise_on_failure)
