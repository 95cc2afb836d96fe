"""Small dense algebra of the kernels: the one 6x6 LU solve, a condition number, scalar helpers.

The LU factorisation :func:`_lu6` and its substitution :func:`_lu_solve6` are the 6x6 solver
of every compiled site (plant forward dynamics, FK Newton, feedforward, exact inverse
dynamics); :func:`solve6_into` is the two for one right-hand side, and
:func:`frobenius_condition6_into` the condition bound ``||A||_F ||A^-1||_F`` by Gauss-Jordan.
All of them pivot by :func:`_pivot_row`, one rule: the row of the largest magnitude in the
column (the first of equals), and the matrix is singular unless that magnitude is above
:data:`PIVOT_MIN`.

Why ``> 1e-300`` and not ``!= 0``: a pivot below it (the matrices here have entries of order
one, so only a matrix singular to the last bits has one) gives multipliers and a solution
near or beyond the float range, no better than no answer; and ``not big > PIVOT_MIN`` is
also true for a NaN pivot, which ``big == 0.0`` lets through into a NaN solution reported as
a success. For any matrix whose pivots are all above 1e-300 the two rules take the same path,
so the numbers are the same bit for bit.
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np
from numpy.typing import NDArray

from .options import _JIT, _JIT_INLINE, njit

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


# Scalar forms of np.maximum / np.minimum / np.where, with their semantics (no NaN here).
@njit(**_JIT)
def _maximum(a: float, b: float) -> float:
    return a if a >= b else b


@njit(**_JIT)
def _minimum(a: float, b: float) -> float:
    return a if a <= b else b


@njit(**_JIT)
def _select(cond: bool, a: float, b: float) -> float:
    return a if cond else b


@njit(**_JIT)
def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


# ------------------------------------------------------------------------- 6x6 algebra

#: The smallest pivot magnitude a 6x6 elimination accepts (see the module's docstring).
PIVOT_MIN = 1e-300


@njit(**_JIT_INLINE)
def _pivot_row(a: Array, k: int) -> int:
    """Row of the largest ``|a[i, k]|``, ``i >= k`` (the first of equals); -1 if singular."""
    p = k
    big = abs(a[k, k])
    for i in range(k + 1, 6):
        if abs(a[i, k]) > big:
            big, p = abs(a[i, k]), i
    return p if big > PIVOT_MIN else -1


@njit(**_JIT)
def _lu6(a: Array, piv: Array) -> bool:
    """LU of the 6x6 ``a`` in place, partial pivoting; False if singular.

    Row interchanges touch columns ``k..5`` only and the multipliers stay where they were
    computed, so :func:`_lu_solve6` repeats on a right-hand side exactly the operations an
    elimination carrying it along would do (bit for bit).
    """
    n = 6
    for k in range(n):
        p = _pivot_row(a, k)
        piv[k] = p
        if p < 0:
            return False
        if p != k:
            for j in range(k, n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
        inv_piv = a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] / inv_piv
            a[i, k] = f
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
    return True


@njit(**_JIT)
def _lu_solve6(a: Array, piv: Array, x: Array) -> None:
    """Solve in place with the factors of :func:`_lu6`."""
    n = 6
    for k in range(n):
        p = int(piv[k])
        if p != k:
            x[k], x[p] = x[p], x[k]
        xk = x[k]
        for i in range(k + 1, n):
            f = a[i, k]
            if f != 0.0:
                x[i] -= f * xk
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= a[k, j] * x[j]
        x[k] = s / a[k, k]


@njit(**_JIT)
def _solve6(A: Array, b: Array) -> Tuple[Array, bool]:
    """Solve ``A x = b`` for 6x6 ``A`` by LU with partial pivoting; ``ok`` False if singular."""
    a = A.copy()
    x = b.copy()
    piv = np.empty(6)
    if not _lu6(a, piv):
        return x, False
    _lu_solve6(a, piv, x)
    return x, True


@njit(**_JIT)
def solve6_into(A: Array, b: Array, work: Array, x: Array) -> bool:
    """Solve ``A x = b`` (6x6) into ``x``; ``work`` (7, 6): the factors, then the pivots.

    :func:`_lu6` and :func:`_lu_solve6`; ``A`` and ``b`` are not changed. False (``x``
    unspecified) if singular by :func:`_pivot_row`. The operations are those of an
    elimination that carries ``b`` along (multipliers applied on the fly), in the same order.
    """
    for i in range(6):
        x[i] = b[i]
        for j in range(6):
            work[i, j] = A[i, j]
    a, piv = work[0:6], work[6]
    if not _lu6(a, piv):
        return False
    _lu_solve6(a, piv, x)
    return True


@njit(**_JIT)
def frobenius_condition6_into(A: Array, work: Array, inverse: Array) -> float:
    """Bound the 2-norm condition number: ``||A||_F ||A^-1||_F >= cond_2(A)``.

    ``A^-1`` by Gauss-Jordan with the pivots of :func:`_pivot_row`, into ``inverse`` (6, 6),
    ``work`` (6, 6) scratch; inf if ``A`` is singular or not finite. Cheaper than
    :func:`_condition6_into` (no iteration), for a threshold test.
    """
    norm = 0.0
    for i in range(6):
        for j in range(6):
            v = A[i, j]
            if not math.isfinite(v):
                return math.inf
            norm += v * v
            work[i, j] = v
            inverse[i, j] = 1.0 if i == j else 0.0
    for k in range(6):
        p = _pivot_row(work, k)
        if p < 0:
            return math.inf
        if p != k:
            for j in range(6):
                work[k, j], work[p, j] = work[p, j], work[k, j]
                inverse[k, j], inverse[p, j] = inverse[p, j], inverse[k, j]
        inv = 1.0 / work[k, k]
        for j in range(6):
            work[k, j] *= inv
            inverse[k, j] *= inv
        for i in range(6):
            if i != k:
                f = work[i, k]
                if f != 0.0:
                    for j in range(6):
                        work[i, j] -= f * work[k, j]
                        inverse[i, j] -= f * inverse[k, j]
    inv_norm = 0.0
    for i in range(6):
        for j in range(6):
            inv_norm += inverse[i, j] * inverse[i, j]
    return math.sqrt(norm) * math.sqrt(inv_norm)


@njit(**_JIT)
def _condition6(A: Array) -> float:
    """2-norm condition number of a 6x6 matrix (``np.linalg.cond``), inf if singular."""
    return _condition6_into(A, np.empty((6, 6)))


@njit(**_JIT)
def _condition6_into(A: Array, U: Array) -> float:
    """2-norm condition number of a 6x6 matrix ``A``, in the work matrix ``U`` (6, 6).

    One-sided Jacobi (Hestenes): plane rotations make the columns orthogonal; the singular
    values are then their norms. No ``A^T A``, so small singular values keep full accuracy.
    """
    n = 6
    for i in range(n):
        for j in range(n):
            U[i, j] = A[i, j]
    for _ in range(60):
        worst = 0.0
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = beta = gamma = 0.0
                for i in range(n):
                    alpha += U[i, p] * U[i, p]
                    beta += U[i, q] * U[i, q]
                    gamma += U[i, p] * U[i, q]
                scale = math.sqrt(alpha * beta)
                if scale == 0.0 or abs(gamma) <= 1e-16 * scale:
                    continue
                worst = max(worst, abs(gamma) / scale)
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(n):
                    up, uq = U[i, p], U[i, q]
                    U[i, p] = c * up - s * uq
                    U[i, q] = s * up + c * uq
        if worst <= 1e-15:
            break
    big, small = 0.0, math.inf
    for j in range(n):
        norm = 0.0
        for i in range(n):
            norm += U[i, j] * U[i, j]
        norm = math.sqrt(norm)
        big, small = max(big, norm), min(small, norm)
    return big / small if small > 0.0 else math.inf


def condition6(A: Array) -> float:
    """Compiled :func:`_condition6` of a (6, 6) float array."""
    return _condition6(np.array(A, dtype=float))


@njit(**_JIT)
def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one float (its definition: ``min(max(x, lo), hi)``, no NaN here)."""
    v = x if x > lo else lo
    return v if v < hi else hi


@njit(**_JIT)
def _max_abs(x: Array, lo: int, hi: int) -> float:
    """``np.max(np.abs(x[lo:hi]))``: the largest magnitude, NaN if any entry is NaN."""
    m = abs(x[lo])
    if m != m:
        return m
    for i in range(lo + 1, hi):
        v = abs(x[i])
        if v != v:
            return v
        if v > m:
            m = v
    return m
