"""Single-sample paths compiled with numba: the same kernels, no second copy of an equation.

Three things run once per 1 ms step: the plant's RK4 step of the exact model, the
controller's forward kinematics of the measured lengths, and its feedforward (IK + inverse
dynamics + motor current). This module compiles, unchanged, the per-leg kernels (the
``*_leg`` functions) that :mod:`~stewart_model.kinematics`, :mod:`~stewart_model.dynamics`,
:mod:`~stewart_model.actuator` and :mod:`~stewart_model.plant_dynamics` run on floats and
on arrays, and calls them leg by leg: each leg's tuples stay in registers, and what later
stages need is written into preallocated arrays. The plant step allocates nothing: its
workspace (:func:`plant_workspace`) holds every intermediate. Batches (many demands, many
plants, many FK samples) run the same single-sample functions in a compiled loop.

What is written here rather than taken from a kernel is glue only: per-leg tuples into the
6x6 / 6x54 matrices of Kane's method, the plant's equation of motion assembled from them, the
RK4 combination, the Newton iteration, the enhanced and exact models' solves, a 6x6 LU solve
and a condition number. No BLAS/LAPACK from compiled code (numba would bind scipy's second
OpenBLAS; see docs/PERFORMANCE.md). The tests hold every output to the numpy paths (written
separately) to rounding, and every function to this same source run by CPython
(:func:`interpreted`, also ``PlantConfig(backend='python')``) bit for bit.

numba caches the machine code next to this file (``__pycache__``); ``tools/bootstrap.sh``
fills the cache after each build (:func:`warm_up`), so nodes only load it. No ``fastmath``:
IEEE arithmetic, runs are bit-identical from run to run. Every sum is accumulated in the
order of the code it replaced (sums over the 54 partial-velocity columns in column order), so
rearranging loops for speed changed no bit of the results. Indices into the packed arrays
are named: ``C_*`` (plant constants), ``F_*`` (feedforward constants), ``L_*`` (leg table
columns), ``W_*`` (workspace rows), ``O_*`` (output rows).
"""

from __future__ import annotations

import math
import weakref
from collections import namedtuple
from typing import Tuple

import numpy as np
from numpy.typing import NDArray

from . import actuator as _act
from .dynamics import common as _dyc
from .dynamics import enhanced as _dye
from .dynamics import exact as _dyx
from . import kinematics as _kin
from . import plant_dynamics as _plant
from .forward_kinematics import FK_NOT_CONVERGED, FK_OK, FK_SINGULAR

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# error_model='numpy': a float division by zero is IEEE (inf / nan) instead of a per-division
# test that raises ZeroDivisionError (~5 % of the closed-loop step). Inputs are checked
# before the kernels and every result where it leaves them (finite state, status codes), so
# a non-finite value is reported there; the numbers are otherwise the same bit for bit.
_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}
# inline='always' (numba's typed-IR inlining) for the per-leg kernels and the feedforward's
# glue: called out of line, each array view handed over cost an atomic incref/decref pair and
# each tuple a copy through memory (~30 % of a batch feedforward sample, ~5 % of the closed
# loop's step). Inlining reorders no arithmetic: the results are the same bit for bit (the
# tests against the interpreted module).
_JIT_INLINE = dict(_JIT, inline='always')

# :func:`interpreted` loads this source a second time with ``_INTERPRETED`` set: every
# ``njit`` is then the identity and CPython runs the same code (the reference of the tests).
_INTERPRETED = globals().get('_INTERPRETED', False)
if _INTERPRETED:
    def njit(*args, **kwargs):          # noqa: D103  (the identity decorator)
        return args[0] if args and callable(args[0]) else (lambda f: f)
else:
    from numba import njit

# ------------------------------------------------------------ compiled kernels (unchanged)

_rotation_entries = njit(_kin.rotation_entries, **_JIT_INLINE)
_length_leg = njit(_kin.length_leg, **_JIT_INLINE)
_ujoint_leg = njit(_kin.ujoint_leg, **_JIT_INLINE)
_velocity_leg = njit(_kin.velocity_leg, **_JIT_INLINE)
_accel_leg = njit(_kin.accel_leg, **_JIT_INLINE)
_angular_leg = njit(_kin.angular_leg, **_JIT_INLINE)
_jacobian_rows = njit(_kin.jacobian_rows, **_JIT_INLINE)
_rest_accels_leg = njit(_dyx.rest_accels_leg, **_JIT_INLINE)
_accel_sum_leg = njit(_dyx.accel_sum_leg, **_JIT_INLINE)
_loads_leg = njit(_dyx.loads_leg, **_JIT_INLINE)
_reactions_leg = njit(_dyx.reactions_leg, **_JIT_INLINE)
_friction_leg = njit(_dyx.friction_leg, **_JIT_INLINE)
_regdir = njit(_dyc.regdir, **_JIT_INLINE)
_dirs_leg = njit(_dyc.dirs_leg, **_JIT_INLINE)
_platform_kernel = njit(_dyc.platform_kernel, **_JIT_INLINE)
_enhanced_leg = njit(_dye.enhanced_leg, **_JIT_INLINE)
_end_stop_leg = njit(_plant.end_stop_leg, **_JIT_INLINE)
_soft_limit_leg = njit(_plant.soft_limit_leg, **_JIT_INLINE)
_euler_rates_kernel = njit(_plant.euler_rates_kernel, **_JIT_INLINE)
_torque = njit(_act.lead_torque_kernel, **_JIT_INLINE)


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


# The platform constants ``_platform_kernel`` reads (duck-typed ``dynamics.common.DynConstants``).
_PlatformConstants = namedtuple('_PlatformConstants', ('com', 'inertia', 'mass', 'g'))

# ---------------------------------------------------------------- constants vector

#: Columns of the per-leg table :func:`leg_table` builds: the kinematics' ``(T^p, B,
#: u1^p)``, the dynamics' leg constants (``dynamics.common.LC_*`` order) and the screw friction
#: angle ``phi = atan mu^b`` [rad].
LEG_COLUMN_NAMES = (
    'T_x', 'T_y', 'T_z', 'B_x', 'B_y', 'B_z', 'u1_x', 'u1_y', 'u1_z',
    'm_l', 'm_u', 'it', 'da', 'c_s', 'c_u', 'rod_k', 'rod_c', 'phi')
#: Column indices of :data:`LEG_COLUMN_NAMES`: the geometry (9 columns from ``L_GEOMETRY``),
#: the leg constants (``dynamics.common.LC_SIZE`` columns from ``L_LEG_CONSTANTS``), ``phi``.
L_GEOMETRY, L_LEG_CONSTANTS, L_PHI = 0, 9, 17
L_M_L, L_M_U, L_IT, L_DA, L_C_S, L_C_U = 9, 10, 11, 12, 13, 14

#: Layout of the constants vector :func:`pack_constants` builds.
CONSTANT_NAMES = (
    'neutral_height_m', 'd_l', 'd_u', 'g', 'joint_friction', 'inv_reg',
    'mass', 'com_x', 'com_y', 'com_z',
    'I_xx', 'I_xy', 'I_xz', 'I_yx', 'I_yy', 'I_yz', 'I_zx', 'I_zy', 'I_zz',
    'k_t', 'm_r', 'v_reg', 'lam', 'r_b', 'screw_friction',
    'l_min', 'l_max', 'k_stop', 'c_stop', 'friction_passes',
    'current_limit', 'limit_current')
#: Indices of :data:`CONSTANT_NAMES` (``C_COM``, ``C_INERTIA``: the first of 3 and 9).
(C_ZH, C_D_L, C_D_U, C_G, C_JOINT_FRICTION, C_INV_REG, C_MASS, C_COM) = range(8)
C_INERTIA = 10
(C_K_T, C_M_R, C_V_REG, C_LAM, C_R_B, C_SCREW_FRICTION, C_L_MIN, C_L_MAX, C_K_STOP,
 C_C_STOP, C_PASSES, C_CURRENT_LIMIT, C_LIMIT_CURRENT) = range(19, 32)
assert CONSTANT_NAMES[C_COM] == 'com_x' and CONSTANT_NAMES[C_INERTIA] == 'I_xx'
assert CONSTANT_NAMES[C_K_T] == 'k_t' and CONSTANT_NAMES[C_LIMIT_CURRENT] == 'limit_current'


_LEG_TABLES: 'weakref.WeakKeyDictionary[_plant.Platform, Array]' = weakref.WeakKeyDictionary()


def leg_table(platform: _plant.Platform) -> Array:
    """Per-leg data of the six legs as a (6, 18) array (columns :data:`LEG_COLUMN_NAMES`).

    Geometry ``(T^p, B, u1^p)`` (``kinematics._KinConstants``), then masses, inertias and
    joint friction lengths (``dynamics.common.DynConstants.leg_table``), then ``atan mu^b``: every
    per-leg parameter the compiled paths read, so an as-built platform with different legs
    runs the same compiled code. Built once per platform (the forward kinematics asks for it
    on every call) and read-only, as the compiled functions' one signature expects.
    """
    table = _LEG_TABLES.get(platform)
    if table is None:
        kc = _kin.kin_constants(platform)
        dc = _dyc.dyn_constants(platform)
        phi = np.broadcast_to(_plant.actuator_constants(platform).phi, (6,))
        table = np.ascontiguousarray(
            np.concatenate([kc.leg_table, dc.leg_table(), phi[:, None]], axis=1))
        assert table.shape == (6, len(LEG_COLUMN_NAMES))
        table.flags.writeable = False
        _LEG_TABLES[platform] = table
    return table


def pack_constants(platform: _plant.Platform, config: _plant.PlantConfig
                   ) -> Tuple[Array, Array]:
    """Platform, actuator and plant settings as ``(legs (6, 18), constants)`` float arrays."""
    kc = _kin.kin_constants(platform)
    dc = _dyc.dyn_constants(platform)
    ac = _plant.actuator_constants(platform)
    values = (kc.neutral_height_m, dc.d_l, dc.d_u, dc.g, float(dc.any_friction), dc.inv_reg,
              dc.mass) + dc.com + dc.inertia + (
              ac.k_t, ac.m_r, ac.v_reg, ac.lam, ac.r_b, float(ac.screw_friction),
              platform.min_length_m, platform.max_length_m,
              config.end_stop_stiffness_n_per_m, config.end_stop_damping_n_s_per_m,
              float(config.friction_passes), ac.limit, float(config.limit_current))
    assert len(values) == len(CONSTANT_NAMES)
    return leg_table(platform), np.array(values, dtype=float)


# --------------------------------------------------------------------- leg table rows

@njit(**_JIT)
def _geometry_row(L: Array, i: int):
    """``(T^p, B, u1^p)`` of leg ``i`` (the kinematics' leg group)."""
    return (L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6], L[i, 7], L[i, 8])


@njit(**_JIT)
def _constants_row(L: Array, i: int):
    """Return the leg constants of leg ``i`` (``dynamics.common.LC_*`` layout)."""
    return (L[i, 9], L[i, 10], L[i, 11], L[i, 12], L[i, 13], L[i, 14], L[i, 15], L[i, 16])


# Tuples in and out of rows of 2-D arrays (per-leg kernel results kept for a later stage),
# one statement per entry: a loop over a tuple indexes it at run time, far slower.
@njit(**_JIT)
def _put6(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]


@njit(**_JIT)
def _put7(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]


@njit(**_JIT)
def _put9(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]


@njit(**_JIT)
def _put12(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]
    A[i, 9] = t[9]
    A[i, 10] = t[10]
    A[i, 11] = t[11]


@njit(**_JIT)
def _put14(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]
    A[i, 9] = t[9]
    A[i, 10] = t[10]
    A[i, 11] = t[11]
    A[i, 12] = t[12]
    A[i, 13] = t[13]


@njit(**_JIT)
def _put21(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]
    A[i, 9] = t[9]
    A[i, 10] = t[10]
    A[i, 11] = t[11]
    A[i, 12] = t[12]
    A[i, 13] = t[13]
    A[i, 14] = t[14]
    A[i, 15] = t[15]
    A[i, 16] = t[16]
    A[i, 17] = t[17]
    A[i, 18] = t[18]
    A[i, 19] = t[19]
    A[i, 20] = t[20]


@njit(**_JIT)
def _put26(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]
    A[i, 9] = t[9]
    A[i, 10] = t[10]
    A[i, 11] = t[11]
    A[i, 12] = t[12]
    A[i, 13] = t[13]
    A[i, 14] = t[14]
    A[i, 15] = t[15]
    A[i, 16] = t[16]
    A[i, 17] = t[17]
    A[i, 18] = t[18]
    A[i, 19] = t[19]
    A[i, 20] = t[20]
    A[i, 21] = t[21]
    A[i, 22] = t[22]
    A[i, 23] = t[23]
    A[i, 24] = t[24]
    A[i, 25] = t[25]


@njit(**_JIT)
def _row21(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12],
            a[13], a[14], a[15], a[16], a[17], a[18], a[19], a[20])


@njit(**_JIT)
def _row14(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12],
            a[13])


@njit(**_JIT)
def _row9(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8])


@njit(**_JIT)
def _row7(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6])


@njit(**_JIT)
def _row6(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5])


# ------------------------------------------------------------------------- 6x6 algebra

@njit(**_JIT)
def _lu6(a: Array, piv: Array) -> bool:
    """LU of the 6x6 ``a`` in place, partial pivoting; False if singular.

    Row interchanges touch columns ``k..5`` only and the multipliers stay where they were
    computed, so :func:`_lu_solve6` repeats on a right-hand side exactly the operations an
    elimination carrying it along would do (bit for bit).
    """
    n = 6
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big, p = abs(a[i, k]), i
        piv[k] = p
        if not big > 1e-300:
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


# ------------------------------------------------------------ plant: workspace layout
#
# One (rows, 54) float64 array holds every intermediate of a plant step: each block starts at
# a row (``W_*``), a matrix of r rows takes r rows (its columns from 0), a vector one row.
# Row slices of a C array are C arrays, so compiled code takes its views for free.
# ``W_KEY``/``W_VALID`` remember the state the state-dependent blocks belong to, so the
# outputs at the end of a step and the first RK4 stage of the next share them (bit for bit:
# the same computation).

WORKSPACE_COLUMNS = 54
_WS_BLOCKS = (
    ('Y', 6),        # partial velocities: rows unit twists; [v_lower, v_upper, w_leg] 6 c + leg
    ('YSP', 6),      # partial velocities of the leg spin (6, 6)
    ('JT', 6),       # J_l^T: l' per unit twist (rows) and leg (columns) (6, 6)
    ('M', 6),        # generalised mass matrix, legs + top assembly (6, 6)
    ('POSE', 6),     # kinematics groups per leg (6, 21)
    ('VEL', 6),      # (6, 14)
    ('ACC0', 6),     # body accelerations at zero platform acceleration (6, 9)
    ('DIRS', 6),     # regularised friction directions (6, 6)
    ('LU', 6),       # factors of the forward-dynamics matrix (6, 6)
    ('TQ', 6),       # joint friction torques (6, 6)
    ('LOADS', 6),    # body loads (exact inverse dynamics) (6, 9)
    ('H', 1), ('G', 1), ('LEN', 1), ('LDOT', 1), ('LDD0', 1), ('SPIN', 1), ('FSTOP', 1),
    ('KEY', 1), ('VALID', 1),
    ('PIV', 1), ('BASE', 1), ('ACCEL', 1), ('KS', 1), ('SGN', 1), ('KSP', 1), ('KSM', 1),
    ('D', 1), ('T', 1), ('QF', 1), ('TORQUE', 1), ('DRIVE', 1), ('TNET', 1), ('FSCREW', 1),
    ('WK', 1),
    ('K1', 1), ('K2', 1), ('K3', 1), ('K4', 1), ('XS', 1), ('XNEW', 1), ('CUR', 1),
)


def _rows():
    out, r = {}, 0
    for name, n in _WS_BLOCKS:
        out[name] = r
        r += n
    return out, r


_ROW, WORKSPACE_ROWS = _rows()
(W_Y, W_YSP, W_JT, W_M, W_POSE, W_VEL, W_ACC0, W_DIRS, W_LU, W_TQ, W_LOADS, W_H, W_G, W_LEN,
 W_LDOT,
 W_LDD0, W_SPIN, W_FSTOP, W_KEY, W_VALID, W_PIV, W_BASE, W_ACCEL, W_KS, W_SGN, W_KSP, W_KSM,
 W_D, W_T, W_QF, W_TORQUE, W_DRIVE, W_TNET, W_FSCREW, W_WK, W_K1, W_K2, W_K3, W_K4, W_XS,
 W_XNEW, W_CUR) = (_ROW[b[0]] for b in _WS_BLOCKS)


def plant_workspace() -> Array:
    """Return a fresh workspace for the compiled plant functions.

    (:data:`WORKSPACE_ROWS`, :data:`WORKSPACE_COLUMNS`) floats.
    """
    return np.zeros((WORKSPACE_ROWS, WORKSPACE_COLUMNS))


# ------------------------------------------------------------------ plant: evaluation

@njit(**_JIT)
def _unit_column(Y: Array, Ysp: Array, Jt: Array, k: int, i: int, v, d_l: float,
                 d_u: float) -> None:
    """Partial velocities of leg ``i`` for unit twist ``k`` (its velocity group ``v``)."""
    Y[k, i], Y[k, 6 + i], Y[k, 12 + i] = d_l * v[7], d_l * v[8], d_l * v[9]
    Y[k, 18 + i] = v[3] - d_u * v[7]
    Y[k, 24 + i] = v[4] - d_u * v[8]
    Y[k, 30 + i] = v[5] - d_u * v[9]
    Y[k, 36 + i], Y[k, 42 + i], Y[k, 48 + i] = v[11], v[12], v[13]
    Ysp[k, i] = v[10]
    Jt[k, i] = v[6]


@njit(**_JIT)
def _kane_mass(Y: Array, L: Array, M: Array) -> None:
    """Compute ``M = Y diag(w) Y^T`` (upper triangle mirrored).

    ``w`` are the weights of the partial velocity columns: per column ``6 q + leg`` the
    leg's ``m_l`` (``q < 3``), ``m_u`` (``q < 6``) or ``it``. Each entry sums its 54 terms
    ``(Y_ik w_k) Y_jk`` in column order; the 21 entries accumulate side by side (independent
    chains, in registers).
    """
    s00 = s01 = s02 = s03 = s04 = s05 = s11 = s12 = s13 = s14 = s15 = 0.0
    s22 = s23 = s24 = s25 = s33 = s34 = s35 = s44 = s45 = s55 = 0.0
    for q in range(9):
        col = L_M_L + q // 3
        for leg in range(6):
            k = 6 * q + leg
            w = L[leg, col]
            b0, b1, b2, b3, b4, b5 = Y[0, k], Y[1, k], Y[2, k], Y[3, k], Y[4, k], Y[5, k]
            a0, a1, a2, a3, a4, a5 = b0 * w, b1 * w, b2 * w, b3 * w, b4 * w, b5 * w
            s00 += a0 * b0
            s01 += a0 * b1
            s02 += a0 * b2
            s03 += a0 * b3
            s04 += a0 * b4
            s05 += a0 * b5
            s11 += a1 * b1
            s12 += a1 * b2
            s13 += a1 * b3
            s14 += a1 * b4
            s15 += a1 * b5
            s22 += a2 * b2
            s23 += a2 * b3
            s24 += a2 * b4
            s25 += a2 * b5
            s33 += a3 * b3
            s34 += a3 * b4
            s35 += a3 * b5
            s44 += a4 * b4
            s45 += a4 * b5
            s55 += a5 * b5
    M[0, 0], M[0, 1], M[0, 2], M[0, 3], M[0, 4], M[0, 5] = s00, s01, s02, s03, s04, s05
    M[1, 1], M[1, 2], M[1, 3], M[1, 4], M[1, 5] = s11, s12, s13, s14, s15
    M[2, 2], M[2, 3], M[2, 4], M[2, 5] = s22, s23, s24, s25
    M[3, 3], M[3, 4], M[3, 5], M[4, 4], M[4, 5], M[5, 5] = s33, s34, s35, s44, s45, s55


@njit(**_JIT)
def _same_state(x: Array, ws: Array) -> bool:
    """Tell whether the state-dependent blocks of ``ws`` belong to ``x`` (bit for bit)."""
    if ws[W_VALID, 0] == 0.0:
        return False
    key = ws[W_KEY]
    for j in range(12):
        a, b = key[j], x[j]                   # equal, and zeros of the same sign
        if a != b or math.copysign(1.0, a) != math.copysign(1.0, b):
            return False
    return True


@njit(**_JIT)
def _state_terms(x: Array, L: Array, c: Array, ws: Array) -> None:
    """Compute the state terms at state ``x`` (12,) into ``ws``.

    Kinematics, partial velocities, ``M``, ``h``, friction directions and end stops: one
    sample of ``dynamics.exact.exact_state``.
    """
    zh, d_l, d_u, g = c[C_ZH], c[C_D_L], c[C_D_U], c[C_G]
    inv_reg, v_reg = c[C_INV_REG], c[C_V_REG]
    Y = ws[W_Y:W_Y + 6]
    Ysp = ws[W_YSP:W_YSP + 6]
    Jt = ws[W_JT:W_JT + 6]
    M = ws[W_M:W_M + 6]
    H = ws[W_H]
    G = ws[W_G]
    POSE = ws[W_POSE:W_POSE + 6]
    VEL = ws[W_VEL:W_VEL + 6]
    ACC0 = ws[W_ACC0:W_ACC0 + 6]
    DIRS = ws[W_DIRS:W_DIRS + 6]
    R = _rotation_entries(x[3], x[4], x[5])
    px, py, pz = x[0], x[1], x[2] + zh
    v0, v1, v2, w0, w1, w2 = x[6], x[7], x[8], x[9], x[10], x[11]
    sqrt = math.sqrt
    for i in range(6):
        geo = _geometry_row(L, i)
        pg = _ujoint_leg(R, _length_leg(R, px, py, pz, geo, sqrt), geo, sqrt)
        vg = _velocity_leg(pg, v0, v1, v2, w0, w1, w2)
        ag = _accel_leg(pg, vg, w0, w1, w2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        gg = _angular_leg(pg, vg, ag, w0, w1, w2, 0.0, 0.0, 0.0)
        # partial velocities: the velocity kernel at the six unit twists
        _unit_column(Y, Ysp, Jt, 0, i, _velocity_leg(pg, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0), d_l, d_u)
        _unit_column(Y, Ysp, Jt, 1, i, _velocity_leg(pg, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0), d_l, d_u)
        _unit_column(Y, Ysp, Jt, 2, i, _velocity_leg(pg, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0), d_l, d_u)
        _unit_column(Y, Ysp, Jt, 3, i, _velocity_leg(pg, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0), d_l, d_u)
        _unit_column(Y, Ysp, Jt, 4, i, _velocity_leg(pg, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0), d_l, d_u)
        _unit_column(Y, Ysp, Jt, 5, i, _velocity_leg(pg, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), d_l, d_u)
        a0 = _rest_accels_leg(ag, gg, d_l, d_u)
        ld0 = _loads_leg(pg, vg, a0, _constants_row(L, i), g)
        G[i], G[6 + i], G[12 + i], G[18 + i], G[24 + i] = ld0[0], ld0[1], ld0[2], ld0[3], ld0[4]
        G[30 + i], G[36 + i], G[42 + i], G[48 + i] = ld0[5], ld0[6], ld0[7], ld0[8]
        _put21(POSE, i, pg)
        _put14(VEL, i, vg)
        _put9(ACC0, i, a0)
        _put6(DIRS, i, _dirs_leg(vg, w0, w1, w2, inv_reg, sqrt, math.tanh, _maximum, _regdir))
        ws[W_LEN, i], ws[W_LDOT, i], ws[W_LDD0, i] = pg[6], vg[6], ag[3]
        ws[W_SPIN, i] = math.tanh(vg[6] / v_reg)
        ws[W_FSTOP, i] = _end_stop_leg(pg[6], vg[6], c[C_L_MIN], c[C_L_MAX], c[C_K_STOP],
                                       c[C_C_STOP], _select, _minimum, _maximum)
    # M = Y diag(weights) Y^T + Ysp diag(da) Ysp^T + M_p, each sum over columns in order.
    _kane_mass(Y, L, M)
    for i in range(6):
        for j in range(i, 6):
            t = 0.0
            for k in range(6):
                t += Ysp[i, k] * L[k, L_DA] * Ysp[j, k]
            M[i, j] += t
            M[j, i] = M[i, j]
    h0 = h1 = h2 = h3 = h4 = h5 = 0.0               # H = Y G, six chains side by side
    for k in range(54):
        gk = G[k]
        h0 += Y[0, k] * gk
        h1 += Y[1, k] * gk
        h2 += Y[2, k] * gk
        h3 += Y[3, k] * gk
        h4 += Y[4, k] * gk
        h5 += Y[5, k] * gk
    H[0], H[1], H[2], H[3], H[4], H[5] = h0, h1, h2, h3, h4, h5
    Mp, hp = _platform_kernel(R, w0, w1, w2, _PlatformConstants(
        (c[C_COM], c[C_COM + 1], c[C_COM + 2]),
        (c[C_INERTIA], c[C_INERTIA + 1], c[C_INERTIA + 2], c[C_INERTIA + 3],
         c[C_INERTIA + 4], c[C_INERTIA + 5], c[C_INERTIA + 6], c[C_INERTIA + 7],
         c[C_INERTIA + 8]), c[C_MASS], g))
    for i in range(6):
        H[i] += hp[i]
        for j in range(6):
            M[i, j] += Mp[i][j]
    for j in range(12):
        ws[W_KEY, j] = x[j]
    ws[W_VALID, 0] = 1.0


@njit(**_JIT)
def _forward(currents: Array, L: Array, c: Array, ws: Array) -> bool:
    """Solve the forward dynamics at the state of ``ws`` for limited ``currents``.

    The equation of ``plant_dynamics._plant_solve``: accelerations into ``W_ACCEL``, screw
    forces into ``W_FSCREW``; False if the mass matrix is singular.

    ``(M + J_l^T diag(k_sigma m_r) J_l) u' = J_l^T (k_sigma (K_t i - m_r l''_0) + F_stop)
    - h + Q_fric``, with the screws' power-flow signs and the joint-friction torques made
    consistent by ``friction_passes`` fixed-point passes from zero friction. A pass whose
    power-flow signs equal the last one's has the same ``k_sigma``, so the same matrix and
    factors; ``tan`` is evaluated once per leg and sign.
    """
    d_l, d_u, g = c[C_D_L], c[C_D_U], c[C_G]
    joint_friction = c[C_JOINT_FRICTION] > 0.0
    k_t, m_r, lam, r_b = c[C_K_T], c[C_M_R], c[C_LAM], c[C_R_B]
    passes = int(c[C_PASSES])
    if not (joint_friction or c[C_SCREW_FRICTION] > 0.0):
        passes = 1
    Y = ws[W_Y:W_Y + 6]
    Jt = ws[W_JT:W_JT + 6]
    M = ws[W_M:W_M + 6]
    LU = ws[W_LU:W_LU + 6]
    TQ = ws[W_TQ:W_TQ + 6]
    POSE = ws[W_POSE:W_POSE + 6]
    VEL = ws[W_VEL:W_VEL + 6]
    ACC0 = ws[W_ACC0:W_ACC0 + 6]
    DIRS = ws[W_DIRS:W_DIRS + 6]
    piv = ws[W_PIV]
    base = ws[W_BASE]
    accel = ws[W_ACCEL]
    ks = ws[W_KS]
    sgn = ws[W_SGN]
    ksp = ws[W_KSP]
    ksm = ws[W_KSM]
    D = ws[W_D]
    T = ws[W_T]
    qf = ws[W_QF]
    torque = ws[W_TORQUE]
    drive = ws[W_DRIVE]
    t_net = ws[W_TNET]
    f_screw = ws[W_FSCREW]
    wk = ws[W_WK]
    for i in range(6):
        torque[i] = k_t * currents[i]
        drive[i] = torque[i] - m_r * ws[W_LDD0, i]
        t_net[i] = drive[i]
        qf[i] = 0.0
        sgn[i] = 2.0                          # no sign yet
        ksp[i] = math.nan                     # k_sigma of sign +1 / -1, when computed
        ksm[i] = math.nan
        for k in range(6):
            TQ[i, k] = 0.0
    for p in range(passes):
        same = True
        for i in range(6):
            s = _sgn(t_net[i])
            if s != sgn[i]:
                same = False
                sgn[i] = s
                if s > 0.0:
                    if math.isnan(ksp[i]):
                        ksp[i] = 1.0 / (r_b * math.tan(lam + s * ws[W_SPIN, i] * L[i, L_PHI]))
                    ks[i] = ksp[i]
                elif s < 0.0:
                    if math.isnan(ksm[i]):
                        ksm[i] = 1.0 / (r_b * math.tan(lam + s * ws[W_SPIN, i] * L[i, L_PHI]))
                    ks[i] = ksm[i]
                else:
                    ks[i] = 1.0 / (r_b * math.tan(lam + s * ws[W_SPIN, i] * L[i, L_PHI]))
        if not same:
            for k in range(6):
                wk[k] = ks[k] * m_r
            for i in range(6):
                for j in range(i, 6):
                    s = 0.0
                    for k in range(6):
                        s += Jt[i, k] * wk[k] * Jt[j, k]
                    LU[i, j] = M[i, j] + s
                    LU[j, i] = M[j, i] + s
            for k in range(6):
                wk[k] = ks[k] * drive[k] + ws[W_FSTOP, k]
            for i in range(6):
                s = 0.0
                for k in range(6):
                    s += Jt[i, k] * wk[k]
                base[i] = s - ws[W_H, i]
            if not _lu6(LU, piv):
                return False
        for i in range(6):
            accel[i] = base[i] + qf[i]
        _lu_solve6(LU, piv, accel)
        for i in range(6):
            s = 0.0
            for k in range(6):
                s += accel[k] * Jt[k, i]
            t_net[i] = torque[i] - m_r * (s + ws[W_LDD0, i])
            f_screw[i] = ks[i] * t_net[i]
        if joint_friction and p < passes - 1:
            for j in range(54):
                D[j] = 0.0
            for k in range(6):
                ak = accel[k]
                for j in range(54):
                    D[j] += ak * Y[k, j]
            for i in range(6):
                pg = _row21(POSE, i)
                dd = (D[i], D[6 + i], D[12 + i], D[18 + i], D[24 + i], D[30 + i], D[36 + i],
                      D[42 + i], D[48 + i])
                ld = _loads_leg(pg, _row14(VEL, i), _accel_sum_leg(_row9(ACC0, i), dd),
                                _constants_row(L, i), g)
                rg = _reactions_leg(pg, ld, f_screw[i] + ws[W_FSTOP, i], _row6(TQ, i), d_l,
                                    d_u)
                tq = _friction_leg(rg, _row6(DIRS, i), L[i, L_C_S], L[i, L_C_U], math.sqrt)
                _put6(TQ, i, tq)
                T[i], T[6 + i], T[12 + i] = tq[0] + tq[3], tq[1] + tq[4], tq[2] + tq[5]
            # Q_fric = J_w^T (tau_S + tau_U) - [0; sum tau_U]  (dynamics.exact.friction_q)
            for i in range(6):
                s = 0.0
                for k in range(18):
                    s += Y[i, 36 + k] * T[k]
                qf[i] = s
            for i in range(6):
                qf[3] -= TQ[i, 3]
                qf[4] -= TQ[i, 4]
                qf[5] -= TQ[i, 5]
    return True


@njit(**_JIT)
def _evaluate_into(x: Array, currents: Array, L: Array, c: Array, ws: Array,
                   xdot: Array) -> bool:
    """Compute the state derivative (12,) at ``x`` for limited ``currents`` into ``xdot``.

    Reuses the state terms of ``ws`` when they belong to ``x``.
    """
    if not _same_state(x, ws):
        _state_terms(x, L, c, ws)
    ok = _forward(currents, L, c, ws)
    xdot[0], xdot[1], xdot[2] = x[6], x[7], x[8]
    xdot[3], xdot[4], xdot[5] = _euler_rates_kernel(x[4], x[5], x[9], x[10], x[11])
    for j in range(6):
        xdot[6 + j] = ws[W_ACCEL, j]
    return ok


@njit(**_JIT)
def _rk4_into(x: Array, currents: Array, h: float, substeps: int, L: Array, c: Array,
              ws: Array, out: Array) -> bool:
    """Take ``substeps`` classical RK4 steps of ``h`` from ``x`` with the currents held.

    The result goes into ``out`` (may be ``x``); False (``out`` unspecified) if a mass
    matrix is singular.
    """
    k1 = ws[W_K1]
    k2 = ws[W_K2]
    k3 = ws[W_K3]
    k4 = ws[W_K4]
    xs = ws[W_XS]
    xn = ws[W_XNEW]
    for j in range(12):
        xn[j] = x[j]
    for _ in range(substeps):
        if not _evaluate_into(xn, currents, L, c, ws, k1):
            return False
        for j in range(12):
            xs[j] = xn[j] + (0.5 * h) * k1[j]
        if not _evaluate_into(xs, currents, L, c, ws, k2):
            return False
        for j in range(12):
            xs[j] = xn[j] + (0.5 * h) * k2[j]
        if not _evaluate_into(xs, currents, L, c, ws, k3):
            return False
        for j in range(12):
            xs[j] = xn[j] + h * k3[j]
        if not _evaluate_into(xs, currents, L, c, ws, k4):
            return False
        for j in range(12):
            xn[j] = xn[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    for j in range(12):
        out[j] = xn[j]
    return True


@njit(**_JIT)
def _limit(currents: Array, c: Array, out: Array) -> bool:
    """Apply the drive's current limit (``PlantConfig.limit_current``) into ``out``.

    False if a current is not finite.
    """
    lim = c[C_CURRENT_LIMIT]
    clip = c[C_LIMIT_CURRENT] > 0.0
    for i in range(6):
        v = currents[i]
        if not math.isfinite(v):
            return False
        out[i] = _minimum(_maximum(v, -lim), lim) if clip else v
    return True


#: Status codes of :func:`plant_advance` and :func:`plant_outputs`.
PLANT_OK, PLANT_BAD_CURRENTS, PLANT_SINGULAR, PLANT_NOT_FINITE = 0, 1, 2, 3


@njit(**_JIT)
def _advance(x: Array, currents: Array, h: float, substeps: int, L: Array, c: Array,
             ws: Array) -> int:
    cur = ws[W_CUR]
    if not _limit(currents, c, cur):
        return PLANT_BAD_CURRENTS
    xn = ws[W_XNEW]
    if not _rk4_into(x, cur, h, substeps, L, c, ws, xn):
        return PLANT_SINGULAR
    for j in range(12):
        if not math.isfinite(xn[j]):
            return PLANT_NOT_FINITE
    for j in range(12):
        x[j] = xn[j]
    return PLANT_OK


def plant_advance(x: Array, currents: Array, h_s: float, substeps: int, legs: Array,
                  constants: Array, workspace: Array) -> int:
    """Advance one plant step in place.

    ``x`` (12,) advanced by ``substeps`` RK4 steps of ``h_s`` [s] with ``currents`` (6,) [A]
    held (limited as the constants say).

    Returns :data:`PLANT_OK`, or a status (``x`` unchanged): :data:`PLANT_BAD_CURRENTS`
    (not finite), :data:`PLANT_SINGULAR` (singular mass matrix), :data:`PLANT_NOT_FINITE`
    (the new state is not finite: step too large for the end stops).
    """
    return _advance(x, currents, h_s, substeps, legs, constants, workspace)


#: Rows of the (10, 6) array :func:`plant_outputs` fills (``plant_dynamics.OUTPUT_ROWS``).
OUT_ROWS = _plant.OUTPUT_ROWS
(O_ACCEL, O_LENGTHS, O_RATES, O_SCREW, O_STOP, O_CURRENTS, O_SATURATED, O_POSE,
 O_TWIST) = range(9)
assert OUT_ROWS[O_SATURATED] == 'current_saturated' and OUT_ROWS[O_TWIST] == 'twist'


@njit(**_JIT)
def _outputs(x: Array, currents: Array, L: Array, c: Array, ws: Array, out: Array) -> int:
    cur = ws[W_CUR]
    if not _limit(currents, c, cur):
        return PLANT_BAD_CURRENTS
    lim = c[C_CURRENT_LIMIT]
    if not _same_state(x, ws):
        _state_terms(x, L, c, ws)
    if not _forward(cur, L, c, ws):
        return PLANT_SINGULAR
    for i in range(6):
        out[O_ACCEL, i] = ws[W_ACCEL, i]
        out[O_LENGTHS, i] = ws[W_LEN, i]
        out[O_RATES, i] = ws[W_LDOT, i]
        out[O_SCREW, i] = ws[W_FSCREW, i]
        out[O_STOP, i] = ws[W_FSTOP, i]
        out[O_CURRENTS, i] = cur[i]
        out[O_SATURATED, i] = 1.0 if abs(currents[i]) > lim else 0.0
        out[O_POSE, i] = x[i]
        out[O_TWIST, i] = x[6 + i]
        out[O_TWIST + 1, i] = 0.0
    return PLANT_OK


def plant_outputs(x: Array, currents: Array, legs: Array, constants: Array, workspace: Array,
                  out: Array) -> int:
    """Compute what the plant publishes at state ``x`` with ``currents`` applied.

    Into ``out`` (10, 6), rows :data:`OUT_ROWS` (``current_saturated`` as 0/1); a status as
    :func:`plant_advance`.
    """
    return _outputs(x, currents, legs, constants, workspace, out)


@njit(**_JIT)
def _advance_outputs(x: Array, currents: Array, h: float, substeps: int, L: Array, c: Array,
                     ws: Array, out: Array) -> int:
    status = _advance(x, currents, h, substeps, L, c, ws)
    if status != PLANT_OK:
        return status
    return _outputs(x, currents, L, c, ws, out)


def plant_advance_outputs(x: Array, currents: Array, h_s: float, substeps: int, legs: Array,
                          constants: Array, workspace: Array, out: Array) -> int:
    """:func:`plant_advance` then :func:`plant_outputs` at the new state, in one call."""
    return _advance_outputs(x, currents, h_s, substeps, legs, constants, workspace, out)


@njit(**_JIT)
def _encoder_readings(out: Array, offsets: Array, quantum: float, dt: float,
                      last_counts: Array, first: bool, meas: Array) -> None:
    """Compute the leg sensors from a :func:`plant_outputs` array.

    ``meas`` (3, 6) rows length [m], velocity [m/s], force [N]; ``last_counts`` (6,) updated
    in place.

    The encoder reads the true length plus its zero offset, quantised to ``quantum``
    (counts rounded half to even, as ``np.round``; 0: ideal, the true rate); the velocity is
    the count difference over ``dt`` (0 on the ``first`` reading); the load cell reads the
    screw plus end-stop force (``stewart_sim.plant.core`` documents the sensor model).
    """
    for i in range(6):
        reading = out[O_LENGTHS, i] + offsets[i]
        if quantum > 0.0:
            counts = np.rint(reading / quantum)
            meas[0, i] = counts * quantum
            meas[1, i] = 0.0 if first else (counts - last_counts[i]) * quantum / dt
        else:
            counts = reading
            meas[0, i] = reading
            meas[1, i] = out[O_RATES, i]
        last_counts[i] = counts
        meas[2, i] = out[O_SCREW, i] + out[O_STOP, i]


#: Leg sensors from a :func:`plant_outputs` array (``plant_dynamics.encoder_readings``).
encoder_readings = _encoder_readings


# ----------------------------------------------------------------- plant: drive step

#: Slots of the drive's constants (``stewart_sim.plant.core.PlantCore``): the largest accepted
#: command [A], the hand-back slew per step [A], the soft limits [m], twice the braking
#: deceleration [m/s^2], the velocity [A s/m] and position [A/m] gains, the encoder quantum
#: [m] and the step [s].
(DRIVE_MAX_COMMAND, DRIVE_SLEW_STEP, DRIVE_S_MIN, DRIVE_S_MAX, DRIVE_A2, DRIVE_KV, DRIVE_KP,
 DRIVE_QUANTUM, DRIVE_DT) = range(9)
DRIVE_CONSTANTS = 9
#: Rows of the drive's state (DRIVE_ROWS, 6): the currents applied over the last step [A],
#: the encoders' zero offsets [m] and last counts, the legs the soft limits changed (0/1),
#: the currents being worked on [A], and flags (``[0]``: handing back after the safe state,
#: ``[1]``: the number of legs the soft limits changed).
DS_APPLIED, DS_OFFSETS, DS_COUNTS, DS_ENGAGED, DS_WORK, DS_FLAGS = range(6)
DRIVE_ROWS = 6
#: Rows of the array :func:`plant_drive_step` fills: the outputs (:data:`OUT_ROWS`), then the
#: sensor readings (length [m], velocity [m/s], force [N]).
DRIVE_OUT_ROWS = len(OUT_ROWS) + 3
#: Status of :func:`plant_drive_step` for a command it does not accept (the state unchanged).
DRIVE_REJECTED = 4


@njit(**_JIT)
def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one float (its definition: ``min(max(x, lo), hi)``, no NaN here)."""
    v = x if x > lo else lo
    return v if v < hi else hi


@njit(**_JIT)
def _drive_step(x: Array, command: Array, h: float, substeps: int, L: Array, c: Array,
                ws: Array, d: Array, ds: Array, out: Array, check: bool, transfer: bool,
                soft: bool) -> int:
    """Take one step of the plant through its drive, in one call.

    The drive (``stewart_sim.plant.core.PlantCore.step``): ``check`` the command (6,) [A]
    (finite, within ``d[DRIVE_MAX_COMMAND]``; else :data:`DRIVE_REJECTED` and nothing
    changes); with ``transfer`` and the hand-back flag set, move it from the last applied
    currents by at most ``d[DRIVE_SLEW_STEP]`` (the flag clears once nothing is moved);
    with ``soft``, the soft stroke limits of :func:`plant_dynamics.soft_limit_leg` at the
    lengths and rates of the current state (a leg inside its envelope passes unchanged). Then
    :func:`plant_advance_outputs` with those currents (``x`` (12,) in place, ``substeps`` RK4
    steps of ``h`` [s]), the outputs into ``out[:10]`` and the encoders and
    load cells of :func:`encoder_readings` into ``out[10:13]``. ``ds``
    (:data:`DRIVE_ROWS`, 6) holds the applied currents, offsets, counts, the soft limits'
    legs and the flags (rows ``DS_*``). Returns :data:`PLANT_OK` or a status.
    """
    cur = ds[DS_WORK]
    lim = d[DRIVE_MAX_COMMAND]
    for i in range(6):
        v = command[i]
        if check and not (math.isfinite(v) and abs(v) <= lim):
            return DRIVE_REJECTED
        cur[i] = v
    applied = ds[DS_APPLIED]
    if transfer and ds[DS_FLAGS, 0] != 0.0:   # bounded hand-back after the safe state
        du = d[DRIVE_SLEW_STEP]
        same = True
        for i in range(6):
            s = _clip(cur[i], applied[i] - du, applied[i] + du)
            same = same and s == cur[i]
            cur[i] = s
        if same:
            ds[DS_FLAGS, 0] = 0.0
    engaged = 0
    if soft:                                  # at the lengths and rates of this state
        if not _same_state(x, ws):
            _state_terms(x, L, c, ws)
        for i in range(6):
            o = _soft_limit_leg(cur[i], ws[W_LEN, i], ws[W_LDOT, i], d[DRIVE_S_MIN],
                                d[DRIVE_S_MAX], d[DRIVE_A2], d[DRIVE_KV], d[DRIVE_KP],
                                math.sqrt, _minimum, _maximum)
            ds[DS_ENGAGED, i] = 0.0
            if o != cur[i]:
                ds[DS_ENGAGED, i] = 1.0
                engaged += 1
                cur[i] = o
    ds[DS_FLAGS, 1] = engaged
    status = _advance_outputs(x, cur, h, substeps, L, c, ws, out)
    if status != PLANT_OK:
        return status
    for i in range(6):
        applied[i] = cur[i]
    _encoder_readings(out, ds[DS_OFFSETS], d[DRIVE_QUANTUM], d[DRIVE_DT], ds[DS_COUNTS],
                      False, out[len(OUT_ROWS):])
    return PLANT_OK


#: One step of the plant through its drive (:func:`_drive_step`; called directly, one Python
#: call per step).
plant_drive_step = _drive_step


# ----------------------------------------------------------------- plant: N plants

@njit(**_JIT)
def _advance_batch(X: Array, currents: Array, h: float, substeps: int, Ls: Array, Cs: Array,
                   ws: Array, status: IntArray, out: Array, with_outputs: bool, start: int,
                   stop: int) -> int:
    """Advance plants ``start:stop`` of a batch in place; return the number of failures.

    Plant ``n`` of ``X`` (N, 12) advanced in place by :func:`_advance` with its own leg
    table ``Ls[n]`` (6, 18) and constants ``Cs[n]``; ``status[n]`` its code (a failed plant
    keeps its state); outputs into ``out[n]`` (N, 10, 6) if asked. Returns the failures.

    One workspace serves every plant of the range in turn (its state terms are marked stale
    before each plant: they belong to the last plant's leg table), so the arithmetic of each
    plant is that of a single :class:`PlantModel` step, bit for bit; ranges with a workspace
    each may run on several threads at once (``nogil``).
    """
    bad = 0
    for n in range(start, stop):
        ws[W_VALID, 0] = 0.0
        x = X[n]
        st = _advance(x, currents[n], h, substeps, Ls[n], Cs[n], ws)
        if st == PLANT_OK and with_outputs:
            st = _outputs(x, currents[n], Ls[n], Cs[n], ws, out[n])
        status[n] = st
        if st != PLANT_OK:
            bad += 1
    return bad


def plant_advance_batch(states: Array, currents: Array, h_s: float, substeps: int,
                        legs: Array, constants: Array, workspace: Array, status: IntArray,
                        out: Array, with_outputs: bool, start: int = 0, stop: int = -1) -> int:
    """Advance N plants, one :func:`plant_advance` each (see :func:`_advance_batch`).

    ``states`` (N, 12), ``currents`` (N, 6), ``legs`` (N, 6, 18), ``constants`` (N, C), ``status``
    (N,) int64, ``out`` (N, 10, 6); only plants ``start:stop`` (``stop`` < 0: to the end);
    returns the number of those that failed.
    """
    return _advance_batch(states, currents, h_s, substeps, legs, constants, workspace, status,
                          out, with_outputs, start, states.shape[0] if stop < 0 else stop)


@njit(**_JIT)
def _outputs_batch(X: Array, currents: Array, Ls: Array, Cs: Array, ws: Array,
                   status: IntArray, out: Array, start: int, stop: int) -> int:
    bad = 0
    for n in range(start, stop):
        ws[W_VALID, 0] = 0.0
        status[n] = _outputs(X[n], currents[n], Ls[n], Cs[n], ws, out[n])
        if status[n] != PLANT_OK:
            bad += 1
    return bad


def plant_outputs_batch(states: Array, currents: Array, legs: Array, constants: Array,
                        workspace: Array, status: IntArray, out: Array, start: int = 0,
                        stop: int = -1) -> int:
    """:func:`plant_outputs` of plants ``start:stop`` (``stop`` < 0: to the end) into ``out``.

    ``out`` (N, 10, 6); returns the number of those plants that failed.
    """
    return _outputs_batch(states, currents, legs, constants, workspace, status, out, start,
                          states.shape[0] if stop < 0 else stop)


# Allocating forms (tests, tools; the plant model uses the two above)

@njit(**_JIT)
def _evaluate(x: Array, currents: Array, L: Array, c: Array):
    ws = np.zeros((WORKSPACE_ROWS, WORKSPACE_COLUMNS))
    xdot = np.empty(12)
    ok = _evaluate_into(x, currents, L, c, ws, xdot)
    return (xdot, ws[W_FSCREW, :6].copy(), ws[W_FSTOP, :6].copy(),
            ws[W_LEN, :6].copy(), ws[W_LDOT, :6].copy(), ok)


@njit(**_JIT)
def _rk4(x: Array, currents: Array, h: float, substeps: int, L: Array, c: Array):
    ws = np.zeros((WORKSPACE_ROWS, WORKSPACE_COLUMNS))
    out = np.empty(12)
    if not _rk4_into(x, currents, h, substeps, L, c, ws, out):
        return x.copy(), False
    return out, True


def evaluate(x: Array, currents: Array, legs: Array, constants: Array
             ) -> Tuple[Array, Array, Array, Array, Array, bool]:
    """Return ``(xdot, screw force, end-stop force, l, l', ok)`` at state ``x`` (12,).

    For limited ``currents`` [SI].
    """
    return _evaluate(x, currents, legs, constants)


def rk4(x: Array, currents: Array, h_s: float, substeps: int, legs: Array, constants: Array
        ) -> Tuple[Array, bool]:
    """Return the state after ``substeps`` RK4 steps of ``h_s`` [s] and ``ok``.

    With limited ``currents``; ``ok`` False if singular.
    """
    return _rk4(x, currents, h_s, substeps, legs, constants)


# ------------------------------------------------------------------ forward kinematics

_FK_OK, _FK_NOT_CONVERGED, _FK_SINGULAR = FK_OK, FK_NOT_CONVERGED, FK_SINGULAR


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


#: Rows of the scratch arrays of :func:`_fk_newton_into`: vectors (6,) and matrices (6, 6).
FK_VECTORS, FK_MATRICES = 7, 3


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
    _jacobian_lengths_into(P, legs, zh, J, lt)
    for i in range(6):
        f[i] = lt[i] - L[i]
    res = _max_abs(f, 0, 6)
    residual, it_done, code = res, 0, _FK_OK
    if res > tol_m:
        converged_or_stopped = False
        for it in range(1, max_iterations + 1):
            # J in pose-rate coordinates: J[:, 3:] E(rpy), E = [Rz Ry e_x, Rz e_y, e_z]
            cb, cg = math.cos(P[4]), math.cos(P[5])
            sb, sg = math.sin(P[4]), math.sin(P[5])
            for i in range(6):
                a, b, c = J[i, 3], J[i, 4], J[i, 5]
                Jp[i, 0], Jp[i, 1], Jp[i, 2] = J[i, 0], J[i, 1], J[i, 2]
                Jp[i, 3] = a * (cg * cb) + b * (sg * cb) + c * -sb
                Jp[i, 4] = a * -sg + b * cg
                Jp[i, 5] = c
                step[i] = -f[i]
            if not _lu6(Jp, piv):
                code = _FK_SINGULAR
                converged_or_stopped = True
                break
            _lu_solve6(Jp, piv, step)
            scale = min(1.0, min(max_step_m / max(_max_abs(step, 0, 3), 1e-300),
                                 max_step_rad / max(_max_abs(step, 3, 6), 1e-300)))
            for i in range(6):
                step[i] = step[i] * scale
                trial[i] = P[i] + step[i]
            _jacobian_lengths_into(trial, legs, zh, Jt, lt)
            for i in range(6):
                f_try[i] = lt[i] - L[i]
            res_try = _max_abs(f_try, 0, 6)
            for _ in range(8):
                if res_try < res or not res_try > tol_m:
                    break
                for i in range(6):
                    step[i] = step[i] * 0.5
                    trial[i] = P[i] + step[i]
                _jacobian_lengths_into(trial, legs, zh, Jt, lt)
                for i in range(6):
                    f_try[i] = lt[i] - L[i]
                res_try = _max_abs(f_try, 0, 6)
            for i in range(6):                      # P, J = trial, Jt
                P[i] = trial[i]
                for j in range(6):
                    J[i, j] = Jt[i, j]
            it_done, residual = it, res_try
            if res_try <= tol_m:
                converged_or_stopped = True
                break
            if not res_try < res:                   # cannot reduce the residual: no solution
                code = _FK_NOT_CONVERGED
                converged_or_stopped = True
                break
            for i in range(6):
                f[i] = f_try[i]
            res = res_try
        if not converged_or_stopped:
            code = _FK_NOT_CONVERGED
    return it_done, residual, code


def fk_newton(lengths_m: Array, initial_pose: Array, legs: Array, neutral_height_m: float,
              tol_m: float, max_iterations: int, max_step_m: float, max_step_rad: float
              ) -> Tuple[Array, Array, int, float, int]:
    """Compiled forward-kinematics iteration for one sample (see :func:`_fk_newton`)."""
    return _fk_newton(lengths_m, initial_pose, legs, neutral_height_m, tol_m,
                      int(max_iterations), max_step_m, max_step_rad)


@njit(**_JIT)
def _fk_batch(L: Array, P0: Array, legs: Array, zh: float, tol_m: float, max_iterations: int,
              max_step_m: float, max_step_rad: float, P: Array, J: Array, it: IntArray,
              residual: Array, code: IntArray, cond: Array) -> None:
    vec = np.empty((FK_VECTORS, 6))
    mat = np.empty((FK_MATRICES, 6, 6))
    Pn, Jn, work = vec[0], mat[0], mat[1]
    for n in range(L.shape[0]):
        itn, rn, cn = _fk_newton_into(L[n], P0[n], legs, zh, tol_m, max_iterations,
                                      max_step_m, max_step_rad, vec, mat)
        finite = True
        for i in range(6):
            P[n, i] = Pn[i]
            for k in range(6):
                J[n, i, k] = Jn[i, k]
                finite = finite and math.isfinite(Jn[i, k])
        it[n], residual[n], code[n] = itn, rn, cn
        cond[n] = _condition6_into(Jn, work) if finite else math.nan


def fk_batch(lengths_m: Array, initial_poses: Array, legs: Array, neutral_height_m: float,
             tol_m: float, max_iterations: int, max_step_m: float, max_step_rad: float,
             poses: Array, jacobians: Array, iterations: IntArray, residuals: Array,
             status: IntArray, conditions: Array) -> None:
    """Run :func:`fk_newton` on N samples ((N, 6) float arrays).

    Into the output arrays (poses (N, 6), Jacobians (N, 6, 6), iterations and status (N,)
    int64, residuals (N,)), with the condition number of each final Jacobian (NaN if not
    finite).
    """
    _fk_batch(lengths_m, initial_poses, legs, neutral_height_m, tol_m, int(max_iterations),
              max_step_m, max_step_rad, poses, jacobians, iterations, residuals, status,
              conditions)


# ------------------------------------------------------------------------- feedforward

#: The compiled model codes: ``model`` arguments index this tuple (``exact`` is computed on
#: the interpreted path, or by the batch kernel with code ``len(COMPILED_MODELS)``). The
#: user-facing list is :data:`stewart_model.feedforward.FEEDFORWARD_MODELS`.
COMPILED_MODELS = ('none', 'rigid', 'enhanced', 'enhanced_paper')

# Duck-typed stand-ins for ``dynamics.common.DynConstants`` (what ``_enhanced_leg`` and
# ``_platform_kernel`` read) and ``params.ActuatorParams`` (what ``actuator.lead_torque_kernel``
# reads).
# Per-leg values (masses, friction, screw friction angle) come from the leg table.
_DynamicsConstants = namedtuple('_DynamicsConstants', (
    'g', 'l_l', 'l_u', 'any_friction', 'inv_reg', 'com', 'inertia', 'mass'))
_ActuatorConstants = namedtuple('_ActuatorConstants', (
    'screw_lead_m', 'screw_radius_m', 'regularisation_velocity_m_s', 'rotor_inertia_kg_m2',
    'screw_inertia_kg_m2'))

#: Layout of the vector :func:`pack_feedforward_constants` builds.
FEEDFORWARD_CONSTANT_NAMES = (
    'neutral_height_m', 'g', 'l_l', 'l_u', 'joint_friction', 'inv_reg', 'com_x', 'com_y',
    'com_z', 'I_xx', 'I_xy', 'I_xz', 'I_yx', 'I_yy', 'I_yz', 'I_zx', 'I_zy', 'I_zz', 'mass',
    'screw_lead_m', 'screw_radius_m', 'regularisation_velocity_m_s', 'rotor_inertia_kg_m2',
    'screw_inertia_kg_m2', 'torque_constant_nm_per_a', 'lead_angle_rad')
#: Indices of :data:`FEEDFORWARD_CONSTANT_NAMES` (``F_COM``, ``F_INERTIA``: the first of 3, 9).
(F_ZH, F_G, F_L_L, F_L_U, F_JOINT_FRICTION, F_INV_REG, F_COM) = range(7)
F_INERTIA, F_MASS, F_ACTUATOR, F_K_T, F_LAM = 9, 18, 19, 24, 25
assert FEEDFORWARD_CONSTANT_NAMES[F_MASS] == 'mass'
assert FEEDFORWARD_CONSTANT_NAMES[F_K_T] == 'torque_constant_nm_per_a'
assert FEEDFORWARD_CONSTANT_NAMES[F_LAM] == 'lead_angle_rad'


def pack_feedforward_constants(platform: _plant.Platform) -> Array:
    """Constants of :func:`feedforward` as one float vector (:data:`FEEDFORWARD_CONSTANT_NAMES`).

    The per-leg ones are in :func:`leg_table`.
    """
    dc = _dyc.dyn_constants(platform)
    a = platform.actuator
    values = ((platform.neutral_height_m, dc.g, dc.l_l, dc.l_u, float(dc.any_friction),
               dc.inv_reg) + dc.com + dc.inertia
              + (dc.mass, a.screw_lead_m, a.screw_radius_m, a.regularisation_velocity_m_s,
                 a.rotor_inertia_kg_m2, a.screw_inertia_kg_m2, a.torque_constant_nm_per_a,
                 _act.lead_angle_rad(a)))
    assert len(values) == len(FEEDFORWARD_CONSTANT_NAMES)
    return np.array(values, dtype=float)


@njit(**_JIT_INLINE)
def _enhanced_rows(pose: Array, vel: Array, acc: Array, w0: float, w1: float, w2: float,
                   dc, L: Array, paper: bool, s_b: Array, s_t: Array, dirs: Array,
                   out: Array, all_columns: bool) -> None:
    """Run :func:`_enhanced_leg` per leg into the rows of ``out``.

    All 26 columns, or the first 12 (what depends on the normal-load signs).
    """
    for i in range(6):
        t = _enhanced_leg(_row21(pose, i), _row14(vel, i), _row7(acc, i), w0, w1, w2, dc,
                          _constants_row(L, i), paper, s_b[i], s_t[i], _row6(dirs, i))
        if all_columns:
            _put26(out, i, t)
        else:
            _put12(out, i, t)


@njit(**_JIT_INLINE)
def _legs_system(E: Array, c0: int, W: Array, c1: int, a: Array, b: Array) -> None:
    """Form ``a = E[:, c0:c0 + 6]^T`` and ``b = W - (sum over legs of E[:, c1:c1 + 6])``.

    The sums leg by leg from zero, as ``E.sum(axis=0)``.
    """
    for j in range(6):
        s = 0.0
        for i in range(6):
            a[j, i] = E[i, c0 + j]
            s += E[i, c1 + j]
        b[j] = W[j] - s


@njit(**_JIT_INLINE)
def _enhanced_solve_into(pose: Array, vel: Array, acc: Array, w0: float, w1: float,
                         w2: float, W: Array, dc, legs_arr: Array, paper: bool,
                         S: Array, F: Array) -> bool:
    """One sample of ``dynamics.enhanced.enhanced_solve``: ``F`` [N] into ``F``; False if singular.

    Only ``F`` is computed (with friction, the friction-free solution is not needed).

    ``S`` (>= 22, 26) scratch: rows 0-5 the legs' terms, 6-11 the directions, 12-17 the 6x6
    system, 18 the right-hand side, 19-20 the normal-load signs, 21 pivots.
    """
    friction = dc.any_friction
    E = S[0:6]
    dirs = S[6:12]
    a = S[12:18]
    b = S[18]
    s_b, s_t, piv = S[19], S[20], S[21]
    for i in range(6):
        _put6(dirs, i, _dirs_leg(_row14(vel, i), w0, w1, w2, dc.inv_reg, math.sqrt, math.tanh,
                                 _maximum, _regdir))
        s_b[i] = 1.0
        s_t[i] = 1.0
    _enhanced_rows(pose, vel, acc, w0, w1, w2, dc, legs_arr, paper, s_b, s_t, dirs, E, True)
    if not friction:                                  # the friction-free system is the one
        _legs_system(E, 12, W, 18, a, b)
        if not _lu6(a, piv):
            return False
        _lu_solve6(a, piv, b)
        for i in range(6):
            F[i] = b[i]
        return True
    _legs_system(E, 0, W, 6, a, b)
    if not _lu6(a, piv):
        return False
    _lu_solve6(a, piv, b)
    lo, hi, big = math.inf, -math.inf, -math.inf
    for i in range(6):
        F[i] = b[i]
        lo = min(lo, F[i])
        hi = max(hi, -E[i, 24])
        big = max(big, E[i, 25])
    if lo >= max(hi, big):                         # every joint load compressive
        return True
    for _ in range(6):
        same = True
        for i in range(6):
            nb = 1.0 if F[i] + E[i, 24] >= 0.0 else -1.0
            nt = 1.0 if F[i] - E[i, 25] >= 0.0 else -1.0
            if nb != s_b[i] or nt != s_t[i]:
                same = False
            s_b[i], s_t[i] = nb, nt
        if same:
            break
        _enhanced_rows(pose, vel, acc, w0, w1, w2, dc, legs_arr, paper, s_b, s_t, dirs, E,
                       False)
        _legs_system(E, 0, W, 6, a, b)
        if not _lu6(a, piv):
            return False
        _lu_solve6(a, piv, b)
        for i in range(6):
            F[i] = b[i]
    return True


@njit(**_JIT)
def _feedforward(P: Array, V: Array, A: Array, legs_arr: Array, c: Array, model: int
                 ) -> Tuple[Array, Array, Array, Array, Array, float, Array, Array, bool]:
    """IK levels, Jacobian, axial force and motor current of one demanded sample.

    ``model`` indexes :data:`COMPILED_MODELS`. Returns ``(lengths, rates, accels,
    spin_accels, J, cond(J), force, current, ok)``: the two parts below (the controller's step
    calls them separately) and the condition number.
    """
    lengths, rates, accels, spin = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    force, current = np.empty(6), np.empty(6)
    J = np.empty((6, 6))
    X = np.empty((FF_SCRATCH_ROWS, FF_SCRATCH_COLUMNS))
    R = _ff_kinematics(P, V, A, legs_arr, c[F_ZH], lengths, rates, accels, spin, J, X)
    ok = _ff_forces(R, X, V, A, legs_arr, c, model, J, rates, accels, spin, force, current)
    return lengths, rates, accels, spin, J, _condition6(J), force, current, ok


def feedforward(pose: Array, twist: Array, accel: Array, legs: Array, constants: Array,
                model: int
                ) -> Tuple[Array, Array, Array, Array, Array, float, Array, Array, bool]:
    """Compiled :func:`_feedforward` (checked float arrays (6,))."""
    return _feedforward(pose, twist, accel, legs, constants, model)


# ------------------------------------------- feedforward in two parts (the controller step)
#
# ``_feedforward`` above is the kinematics, the forces and the condition number in one call
# (the public ``feedforward()``, which returns them all). The controller's compiled step
# (``stewart_control._compiled_step``) needs the parts: the kinematics first (the stroke check
# rejects a demand before any dynamics), the forces only for the demand it uses, the
# condition number only where it decides or is published. ``_feedforward`` is these two, so
# the results are the same (``test_feedforward.py::test_feedforward_parts_equal_feedforward``);
# they write into the caller's arrays. The kinematics groups travel between them as rows of
# the caller's scratch (``ff_scratch``), which also holds the 6x6 solves' work: a caller that
# keeps one (the controller step) allocates nothing per sample.

#: Rows of the feedforward's scratch (:func:`ff_scratch`, ``FF_SCRATCH_COLUMNS`` wide): the
#: six legs' kinematics groups (pose, velocity, acceleration: six rows each), then the work of
#: the model's solve (:func:`_enhanced_solve_into`).
FF_POSE, FF_VEL, FF_ACC, FF_SOLVE, FF_SCRATCH_ROWS = 0, 6, 12, 18, 42
FF_SCRATCH_COLUMNS = 26


def ff_scratch() -> Array:
    """Return a scratch array for the compiled feedforward (:data:`FF_SCRATCH_ROWS`, 26)."""
    return np.empty((FF_SCRATCH_ROWS, FF_SCRATCH_COLUMNS))


@njit(**_JIT_INLINE)
def _ff_kinematics_into(P: Array, V: Array, A: Array, legs_arr: Array, zh: float,
                        lengths: Array, rates: Array, accels: Array, spin: Array, J: Array,
                        pose: Array, vel: Array, acc: Array):
    """Compute the IK levels of one demanded sample; return the rotation entries.

    Into ``lengths, rates, accels, spin`` (6,), the leg Jacobian ``J`` (6, 6) and the kernel
    groups as rows of ``pose``, ``vel``, ``acc`` (6, >= 21 / 14 / 7).
    """
    R = _rotation_entries(P[3], P[4], P[5])
    w0, w1, w2 = V[3], V[4], V[5]
    sqrt = math.sqrt
    for i in range(6):
        geo = _geometry_row(legs_arr, i)
        pg = _ujoint_leg(R, _length_leg(R, P[0], P[1], P[2] + zh, geo, sqrt), geo, sqrt)
        vg = _velocity_leg(pg, V[0], V[1], V[2], w0, w1, w2)
        ag = _accel_leg(pg, vg, w0, w1, w2, A[0], A[1], A[2], A[3], A[4], A[5])
        gg = _angular_leg(pg, vg, ag, w0, w1, w2, A[3], A[4], A[5])
        lengths[i], rates[i], accels[i], spin[i] = pg[6], vg[6], ag[3], gg[0]
        _put6(J, i, _jacobian_rows(pg))
        _put21(pose, i, pg)
        _put14(vel, i, vg)
        _put7(acc, i, ag)
    return R


@njit(**_JIT)
def _ff_kinematics(P: Array, V: Array, A: Array, legs_arr: Array, zh: float,
                   lengths: Array, rates: Array, accels: Array, spin: Array, J: Array,
                   X: Array):
    """Compute the IK levels of one demanded sample for :func:`_ff_forces`.

    Into ``lengths, rates, accels, spin`` (6,), the leg Jacobian ``J`` (6, 6) and the kernel
    groups into the scratch ``X`` (:func:`ff_scratch`); returns the rotation entries.
    """
    return _ff_kinematics_into(P, V, A, legs_arr, zh, lengths, rates, accels, spin, J,
                               X[FF_POSE:FF_POSE + 6], X[FF_VEL:FF_VEL + 6],
                               X[FF_ACC:FF_ACC + 6])


@njit(**_JIT_INLINE)
def _ff_currents(c: Array, legs_arr: Array, force: Array, rates: Array, accels: Array,
                 spin: Array, current: Array) -> None:
    """Motor currents (``actuator.lead_torque_kernel``, leg by leg) for the axial ``force``.

    The lead angle is the packed constant (``actuator.lead_angle_rad``, one ``atan`` per
    platform instead of one per leg and sample; the same value).
    """
    act = _ActuatorConstants(c[F_ACTUATOR], c[F_ACTUATOR + 1], c[F_ACTUATOR + 2],
                             c[F_ACTUATOR + 3], c[F_ACTUATOR + 4])
    k_t, lam = c[F_K_T], c[F_LAM]
    for i in range(6):
        current[i] = _torque(act, lam, legs_arr[i, L_PHI], force[i], rates[i], accels[i],
                             spin[i]) / k_t


@njit(**_JIT_INLINE)
def _ff_forces_into(R, pose: Array, vel: Array, acc: Array, V: Array, A: Array,
                    legs_arr: Array, c: Array, model: int, J: Array, rates: Array,
                    accels: Array, spin: Array, force: Array, current: Array,
                    S: Array) -> bool:
    """Run :func:`_ff_forces` with the scratch ``S`` (>= 22, 26) of the enhanced solve."""
    for i in range(6):
        force[i] = 0.0
        current[i] = 0.0
    if model < 1:
        return True
    dc = _DynamicsConstants(
        c[F_G], c[F_L_L], c[F_L_U], c[F_JOINT_FRICTION] > 0.0, c[F_INV_REG],
        (c[F_COM], c[F_COM + 1], c[F_COM + 2]),
        (c[F_INERTIA], c[F_INERTIA + 1], c[F_INERTIA + 2], c[F_INERTIA + 3],
         c[F_INERTIA + 4], c[F_INERTIA + 5], c[F_INERTIA + 6], c[F_INERTIA + 7],
         c[F_INERTIA + 8]), c[F_MASS])
    w0, w1, w2 = V[3], V[4], V[5]
    # Platform wrench W = M_p accel + h_p (eqs 28, 30; dynamics.common.platform_wrench)
    Mp, hp = _platform_kernel(R, w0, w1, w2, dc)
    W = S[22]
    for i in range(6):
        s = hp[i]
        for j in range(6):
            s += Mp[i][j] * A[j]
        W[i] = s
    f = S[23]
    if model == 1:
        a, piv = S[12:18], S[21]
        for i in range(6):
            for j in range(6):
                a[i, j] = J[j, i]
            f[i] = W[i]
        if not _lu6(a, piv):
            return False
        _lu_solve6(a, piv, f)
    elif not _enhanced_solve_into(pose, vel, acc, w0, w1, w2, W, dc, legs_arr, model == 3, S,
                                  f):
        return False
    for i in range(6):
        force[i] = f[i]
    _ff_currents(c, legs_arr, force, rates, accels, spin, current)
    return True


@njit(**_JIT)
def _ff_forces(R, X: Array, V: Array, A: Array, legs_arr: Array, c: Array, model: int,
               J: Array, rates: Array, accels: Array, spin: Array, force: Array,
               current: Array) -> bool:
    """Compute the axial force and motor current of one demanded sample.

    For the groups :func:`_ff_kinematics` left in the scratch ``X``, into ``force, current``;
    False (and zeros) if a 6x6 system is singular. ``model`` indexes :data:`COMPILED_MODELS`
    (0: zeros). Per-leg masses, friction and screw friction angles come from the leg table.
    """
    ok = _ff_forces_into(R, X[FF_POSE:FF_POSE + 6], X[FF_VEL:FF_VEL + 6],
                         X[FF_ACC:FF_ACC + 6], V, A, legs_arr, c, model, J, rates, accels,
                         spin, force, current, X[FF_SOLVE:FF_SCRATCH_ROWS])
    if not ok:
        for i in range(6):
            force[i] = 0.0
            current[i] = 0.0
    return ok


@njit(**_JIT)
def _feedforward_into(P: Array, V: Array, A: Array, legs_arr: Array, c: Array, model: int,
                      out: Array, J: Array, X: Array) -> bool:
    R = _ff_kinematics(P, V, A, legs_arr, c[F_ZH], out[0], out[1], out[2], out[3], J, X)
    return _ff_forces(R, X, V, A, legs_arr, c, model, J, out[1], out[2], out[3], out[4],
                      out[5])


def feedforward_into(pose: Array, twist: Array, accel: Array, legs: Array, constants: Array,
                     model: int, out: Array, jacobian: Array,
                     scratch: Array | None = None) -> bool:
    """:func:`feedforward` without the condition number, into preallocated arrays.

    ``out`` (6, 6) float rows: lengths [m], rates [m/s], accelerations [m/s^2], leg spin
    accelerations [rad/s^2], axial forces [N], motor currents [A]; ``jacobian`` (6, 6);
    ``scratch`` from :func:`ff_scratch` (a fresh one per call if None). Returns False (forces
    and currents zero) if the model's 6x6 system is singular.
    """
    return _feedforward_into(pose, twist, accel, legs, constants, model, out, jacobian,
                             ff_scratch() if scratch is None else scratch)


# ------------------------------------------------------------ exact inverse dynamics

#: Status codes of the compiled inverse dynamics and the batch feedforward.
ID_OK, ID_SINGULAR, ID_NOT_CONVERGED = 0, 2, 4

_FRICTION_RTOL = _dyx.FRICTION_RTOL
_FRICTION_ATOL_N = _dyx.FRICTION_ATOL_N
_FRICTION_MAX_ITERATIONS = _dyx.FRICTION_MAX_ITERATIONS


@njit(**_JIT)
def _exact_into(P: Array, V: Array, A: Array, L: Array, c: Array, ws: Array, F: Array) -> int:
    """Solve the exact inverse dynamics of one sample (``dynamics.exact.exact_solve``).

    The axial forces into ``F``; :data:`ID_OK`, :data:`ID_SINGULAR` or
    :data:`ID_NOT_CONVERGED`.

    Kane's equations ``J_l^T F + Q_fric = M accel + h`` with the state terms of the plant
    (:func:`_state_terms`, plant constants ``c``), the joint-friction magnitudes iterated to
    the fixed point with the tolerances of ``dynamics.exact.FRICTION_*``. The numpy batch path
    iterates each block of samples until all converged; this one each sample: the two agree
    to the tolerance.
    """
    x = ws[W_XS]
    for j in range(6):
        x[j] = P[j]
        x[6 + j] = V[j]
    if not _same_state(x, ws):
        _state_terms(x, L, c, ws)
    Y = ws[W_Y:W_Y + 6]
    Jt = ws[W_JT:W_JT + 6]
    M = ws[W_M:W_M + 6]
    LU = ws[W_LU:W_LU + 6]
    TQ = ws[W_TQ:W_TQ + 6]
    LOADS = ws[W_LOADS:W_LOADS + 6]
    POSE = ws[W_POSE:W_POSE + 6]
    DIRS = ws[W_DIRS:W_DIRS + 6]
    piv, q, qf, D, T = ws[W_PIV], ws[W_BASE], ws[W_QF], ws[W_D], ws[W_T]
    for i in range(6):
        for j in range(6):
            LU[i, j] = Jt[i, j]
    if not _lu6(LU, piv):
        return ID_SINGULAR
    for i in range(6):                                # M accel + h
        s = ws[W_H, i]
        for j in range(6):
            s += M[i, j] * A[j]
        q[i] = s
    _lu_solve6(LU, piv, q)                            # F without friction
    for i in range(6):
        F[i] = q[i]
    if not c[C_JOINT_FRICTION] > 0.0:
        return ID_OK
    d_l, d_u, g = c[C_D_L], c[C_D_U], c[C_G]
    for j in range(54):                               # body loads at accel: J_b accel
        D[j] = 0.0
    for k in range(6):
        ak = A[k]
        for j in range(54):
            D[j] += ak * Y[k, j]
    for i in range(6):
        dd = (D[i], D[6 + i], D[12 + i], D[18 + i], D[24 + i], D[30 + i], D[36 + i],
              D[42 + i], D[48 + i])
        _put9(LOADS, i, _loads_leg(_row21(POSE, i), _row14(ws[W_VEL:W_VEL + 6], i),
                                   _accel_sum_leg(_row9(ws[W_ACC0:W_ACC0 + 6], i), dd),
                                   _constants_row(L, i), g))
        for k in range(6):
            TQ[i, k] = 0.0
    for _ in range(_FRICTION_MAX_ITERATIONS):
        for i in range(6):
            rg = _reactions_leg(_row21(POSE, i), _row9(LOADS, i), F[i], _row6(TQ, i), d_l, d_u)
            tq = _friction_leg(rg, _row6(DIRS, i), L[i, L_C_S], L[i, L_C_U], math.sqrt)
            _put6(TQ, i, tq)
            T[i], T[6 + i], T[12 + i] = tq[0] + tq[3], tq[1] + tq[4], tq[2] + tq[5]
        for i in range(6):                            # Q_fric (dynamics.exact.friction_q)
            s = 0.0
            for k in range(18):
                s += Y[i, 36 + k] * T[k]
            qf[i] = s
        for i in range(6):
            qf[3] -= TQ[i, 3]
            qf[4] -= TQ[i, 4]
            qf[5] -= TQ[i, 5]
        _lu_solve6(LU, piv, qf)
        change, big = 0.0, 0.0
        for i in range(6):
            f = q[i] - qf[i]
            change = max(change, abs(f - F[i]))
            big = max(big, abs(f))
            F[i] = f
        if change <= _FRICTION_RTOL * big + _FRICTION_ATOL_N:
            return ID_OK
    return ID_NOT_CONVERGED


# ------------------------------------------------------------------ batch feedforward

#: Models of :func:`feedforward_batch`: :data:`COMPILED_MODELS` and ``exact``.
BATCH_MODELS = COMPILED_MODELS + ('exact',)
_EXACT = len(COMPILED_MODELS)


@njit(**_JIT)
def _feedforward_batch(P: Array, V: Array, A: Array, L: Array, ffc: Array, pc: Array,
                       model: int, with_condition: bool, rows: Array, J: Array, cond: Array,
                       status: IntArray, start: int, stop: int) -> int:
    X = np.empty((FF_SCRATCH_ROWS, FF_SCRATCH_COLUMNS))
    S = X[FF_SOLVE:FF_SCRATCH_ROWS]
    buf, work = np.empty((6, 6)), np.empty((6, 6))
    pose, vel, acc = X[FF_POSE:FF_POSE + 6], X[FF_VEL:FF_VEL + 6], X[FF_ACC:FF_ACC + 6]
    ws = np.zeros((WORKSPACE_ROWS, WORKSPACE_COLUMNS))
    bad = 0
    for n in range(start, stop):
        p, v, a, Jn = P[n], V[n], A[n], J[n]
        R = _ff_kinematics_into(p, v, a, L, ffc[F_ZH], buf[0], buf[1], buf[2], buf[3], Jn,
                                pose, vel, acc)
        if model == _EXACT:
            st = _exact_into(p, v, a, L, pc, ws, buf[4])
            if st == ID_OK:
                _ff_currents(ffc, L, buf[4], buf[1], buf[2], buf[3], buf[5])
        else:
            ok = _ff_forces_into(R, pose, vel, acc, v, a, L, ffc, model, Jn, buf[1], buf[2],
                                 buf[3], buf[4], buf[5], S)
            st = ID_OK if ok else ID_SINGULAR
        if st != ID_OK:
            bad += 1
            for i in range(6):
                buf[4, i] = math.nan
                buf[5, i] = math.nan
        status[n] = st
        for k in range(6):
            for i in range(6):
                rows[k, n, i] = buf[k, i]
        cond[n] = _condition6_into(Jn, work) if with_condition else math.nan
    return bad


def feedforward_batch(pose: Array, twist: Array, accel: Array, legs: Array,
                      ff_constants: Array, plant_constants: Array, model: int,
                      with_condition: bool, rows: Array, jacobian: Array, condition: Array,
                      status: IntArray, start: int = 0, stop: int = -1) -> int:
    """Run the single-sample feedforward of :data:`BATCH_MODELS` ``[model]`` on N samples.

    Inputs (N, 6) float arrays; ``rows`` (6, N, 6) lengths, rates, accelerations, spin
    accelerations, forces, currents (NaN forces and currents where ``status`` is not
    :data:`ID_OK`); ``jacobian`` (N, 6, 6); ``condition`` (N,) (NaN unless
    ``with_condition``). Only samples ``start:stop`` (``stop`` < 0: to the end) are computed,
    with scratch arrays of their own (so ranges may run on several threads at once, each
    sample bit for bit as in one call over all); returns the number of those that failed.
    """
    return _feedforward_batch(pose, twist, accel, legs, ff_constants, plant_constants, model,
                              with_condition, rows, jacobian, condition, status, start,
                              pose.shape[0] if stop < 0 else stop)


# --------------------------------------------------------------------------- loading

_INTERPRETED_MODULE = None


def interpreted():
    """Return this module loaded again for CPython: the same functions, ``njit`` the identity.

    The reference the tests hold the compiled functions to (IEEE arithmetic in the same
    order and the same libm: bit for bit), and ``PlantConfig(backend='python')``. About
    400x slower than compiled. Loaded once, as ``stewart_model._compiled_interpreted``.
    """
    global _INTERPRETED_MODULE
    if _INTERPRETED_MODULE is None:
        import importlib.util
        import sys
        name = __package__ + '._compiled_interpreted'
        spec = importlib.util.spec_from_file_location(name, __file__)
        module = importlib.util.module_from_spec(spec)
        module.__dict__['_INTERPRETED'] = True
        sys.modules[name] = module
        spec.loader.exec_module(module)
        _INTERPRETED_MODULE = module
    return _INTERPRETED_MODULE


_LOADED = _INTERPRETED            # interpreted: nothing to compile or load


def warm_up(platform: _plant.Platform | None = None) -> float:
    """Compile (or load from numba's cache) every compiled entry point; returns the seconds.

    ``tools/bootstrap.sh`` calls it after a build (compiling), and :func:`ensure_loaded` at the
    start of a plant or controller, so that loading the machine code (~0.5-1 s, each function
    on its first call) never happens in the middle of a run, where a lockstep partner's
    watchdog would see the pause.
    """
    import time

    global _LOADED
    if platform is None:
        from . import default_platform
        platform = default_platform()
    t0 = time.perf_counter()
    legs, consts = pack_constants(platform, _plant.PlantConfig())
    x = np.zeros(12)
    evaluate(x, np.zeros(6), legs, consts)
    rk4(x, np.zeros(6), 1e-3, 1, legs, consts)
    ws = np.zeros((WORKSPACE_ROWS, WORKSPACE_COLUMNS))
    plant_advance(x, np.zeros(6), 1e-3, 1, legs, consts, ws)
    out = np.zeros((len(OUT_ROWS), 6))
    plant_outputs(x, np.zeros(6), legs, consts, ws, out)
    plant_advance_outputs(x, np.zeros(6), 1e-3, 1, legs, consts, ws, out)
    plant_drive_step(x, np.zeros(6), 1e-3, 1, legs, consts, ws, np.zeros(DRIVE_CONSTANTS),
                     np.zeros((DRIVE_ROWS, 6)), np.zeros((DRIVE_OUT_ROWS, 6)), True, True, True)
    X = np.zeros((2, 12))
    I2 = np.zeros((2, 6))
    L2 = np.ascontiguousarray(np.stack([legs, legs]))
    C2 = np.stack([consts, consts])
    status = np.zeros(2, dtype=np.int64)
    out2 = np.zeros((2, len(OUT_ROWS), 6))
    for with_outputs in (False, True):
        plant_advance_batch(X, I2, 1e-3, 1, L2, C2, ws, status, out2, with_outputs)
    plant_outputs_batch(X, I2, L2, C2, ws, status, out2)
    for quantum in (0.0, 1e-7):
        encoder_readings(out, np.zeros(6), quantum, 1e-3, np.zeros(6), False, np.zeros((3, 6)))
    fk_newton(np.full(6, 1.0), np.zeros(6), legs, consts[0], 1e-12, 30, 0.1, 0.2)
    fk_batch(np.full((1, 6), 1.0), np.zeros((1, 6)), legs, consts[0], 1e-12, 30, 0.1, 0.2,
             np.zeros((1, 6)), np.zeros((1, 6, 6)), np.zeros(1, dtype=np.int64), np.zeros(1),
             np.zeros(1, dtype=np.int64), np.zeros(1))
    condition6(np.eye(6))
    ffc = pack_feedforward_constants(platform)
    z2 = np.zeros((2, 6))
    for model in range(len(BATCH_MODELS)):
        for cond in (False, True):
            feedforward_batch(z2, z2, z2, legs, ffc, consts, model, cond,
                              np.zeros((6, 2, 6)), np.zeros((2, 6, 6)), np.zeros(2),
                              np.zeros(2, dtype=np.int64))
    for model in range(len(COMPILED_MODELS)):
        feedforward(np.zeros(6), np.zeros(6), np.zeros(6), legs, ffc, model)
        feedforward_into(np.zeros(6), np.zeros(6), np.zeros(6), legs, ffc, model,
                         np.zeros((6, 6)), np.zeros((6, 6)))
    _LOADED = True
    return time.perf_counter() - t0


def ensure_loaded(platform: _plant.Platform) -> None:
    """:func:`warm_up` once per process."""
    if not _LOADED:
        warm_up(platform)
