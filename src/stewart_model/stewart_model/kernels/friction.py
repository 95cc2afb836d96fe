"""The joint friction's pieces: the plant's forward dynamics and the exact inverse dynamics.

One home for the pass of the joint-friction fixed point (``dynamics.exact.friction_pass``
and ``friction_q`` on the numpy path): the body accelerations from a platform acceleration,
one leg's joint reactions and friction torques, and the generalised friction force
``Q_fric = J_w^T (tau_S + tau_U) - [0; sum tau_U]``. Inlined into their callers (numba's
``inline='always'``): the same operations in the same order as the loops they replaced.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .layout import L_C_S, L_C_U
from .legs import _friction_leg, _put6, _reactions_leg, _row6
from .options import _JIT_INLINE, njit

Array = NDArray[np.float64]


@njit(**_JIT_INLINE)
def body_accels_into(Y: Array, a: Array, D: Array) -> None:
    """Body accelerations of the 54 partial-velocity columns at platform acceleration ``a``.

    ``D = a Y`` ((6,) by (6, 54)), each column summed over the six rows in order.
    """
    for j in range(54):
        D[j] = 0.0
    for k in range(6):
        ak = a[k]
        for j in range(54):
            D[j] += ak * Y[k, j]


@njit(**_JIT_INLINE)
def leg_accels(D: Array, i: int):
    """Return the nine body-acceleration entries of leg ``i`` from :func:`body_accels_into`."""
    return (D[i], D[6 + i], D[12 + i], D[18 + i], D[24 + i], D[30 + i], D[36 + i], D[42 + i],
            D[48 + i])


@njit(**_JIT_INLINE)
def joint_friction_leg(pg, loads, axial_n: float, TQ: Array, DIRS: Array, L: Array, i: int,
                       T: Array, d_l: float, d_u: float) -> None:
    """One leg's joint reactions and new friction torques (its row of ``TQ``, entries of ``T``).

    The reactions for the leg's body ``loads`` and axial force ``axial_n`` with the torques of
    the last pass (``TQ[i]``); ``T`` holds ``tau_S + tau_U`` per axis (``T[i + 6 axis]``).
    """
    rg = _reactions_leg(pg, loads, axial_n, _row6(TQ, i), d_l, d_u)
    tq = _friction_leg(rg, _row6(DIRS, i), L[i, L_C_S], L[i, L_C_U], math.sqrt)
    _put6(TQ, i, tq)
    T[i], T[6 + i], T[12 + i] = tq[0] + tq[3], tq[1] + tq[4], tq[2] + tq[5]


@njit(**_JIT_INLINE)
def friction_q_into(Y: Array, TQ: Array, T: Array, qf: Array) -> None:
    """``Q_fric = J_w^T (tau_S + tau_U) - [0; sum tau_U]`` into ``qf``.

    ``dynamics.exact.friction_q`` of one sample, from ``TQ`` and ``T`` of
    :func:`joint_friction_leg`.
    """
    for i in range(6):
        s = 0.0
        for k in range(18):
            s += Y[i, 36 + k] * T[k]
        qf[i] = s
    for i in range(6):
        qf[3] -= TQ[i, 3]
        qf[4] -= TQ[i, 4]
        qf[5] -= TQ[i, 5]
