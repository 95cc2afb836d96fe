"""Single-sample paths compiled with numba: the same kernels, no second copy of an equation.

Three things run once per 1 ms step and dominated the suite's cost in CPython: the plant's
RK4 step of the exact model (four evaluations of ~0.2 ms), the controller's forward
kinematics of the measured lengths, and its feedforward (IK + inverse dynamics + motor
current). This module compiles, unchanged, the per-leg kernels that
:mod:`~stewart_model.kinematics`, :mod:`~stewart_model.dynamics`,
:mod:`~stewart_model.actuator` and :mod:`~stewart_model.plant_dynamics` already run on floats
(one sample) and on arrays (batches), and composes them as the interpreted single-sample code
does (``dynamics._exact_state``, ``plant_dynamics._plant_solve``,
``forward_kinematics._forward_one``, ``dynamics._enhanced_solve``).

What is written here rather than taken from a kernel is glue only: per-leg tuples into the
6x6 / 6x54 matrices of Kane's method, the plant's equation of motion assembled from them, the
RK4 combination, the Newton iteration, the enhanced model's solves, a 6x6 LU solve and a
condition number. No BLAS/LAPACK from compiled code (numba would bind scipy's second
OpenBLAS; see docs/PERFORMANCE.md). ``test/model/test_plant_compiled.py`` and
``test/model/test_feedforward.py`` hold every output to the interpreted path to rounding.

numba caches the machine code next to this file (``__pycache__``); ``tools/bootstrap.sh``
fills the cache after each build (:func:`warm_up`), so nodes only load it. No ``fastmath``:
IEEE arithmetic, runs are bit-identical from run to run.
"""

from __future__ import annotations

import math
import weakref
from collections import namedtuple
from typing import Any, Tuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from . import actuator as _act
from . import dynamics as _dyn
from . import kinematics as _kin
from . import plant_dynamics as _plant
from .forward_kinematics import FK_NOT_CONVERGED, FK_OK, FK_SINGULAR

Array = NDArray[np.float64]

_JIT = {'cache': True, 'nogil': True}

# ------------------------------------------------------------ compiled kernels (unchanged)

_rotation_entries = njit(_kin._rotation_entries, **_JIT)
_length_kernel = njit(_kin._length_kernel, **_JIT)
_ujoint_kernel = njit(_kin._ujoint_kernel, **_JIT)
_velocity_kernel = njit(_kin._velocity_kernel, **_JIT)
_accel_kernel = njit(_kin._accel_kernel, **_JIT)
_angular_kernel = njit(_kin._angular_kernel, **_JIT)
_rest_accels_kernel = njit(_dyn._rest_accels_kernel, **_JIT)
_loads_kernel = njit(_dyn._loads_kernel, **_JIT)
_reactions_kernel = njit(_dyn._reactions_kernel, **_JIT)
_friction_kernel = njit(_dyn._friction_kernel, **_JIT)
_regdir = njit(_dyn._regdir, **_JIT)
_platform_kernel = njit(_dyn._platform_kernel, **_JIT)
_end_stop_kernel = njit(_plant._end_stop_kernel, **_JIT)
_euler_rates_kernel = njit(_plant._euler_rates_kernel, **_JIT)
_jacobian_rows = njit(_kin._jacobian_rows, **_JIT)
_enhanced_kernel = njit(_dyn._enhanced_kernel, **_JIT)
_torque = njit(_act._torque, **_JIT)


@njit(**_JIT)
def _maximum(a: float, b: float) -> float:
    return max(a, b)


# The platform constants ``_platform_kernel`` reads (duck-typed ``dynamics._DynConstants``).
_PlatformConstants = namedtuple('_PlatformConstants', ('com', 'inertia', 'mass', 'g'))

# ---------------------------------------------------------------- constants vector

#: Columns of the per-leg table :func:`leg_table` builds (read by index below): the
#: kinematics' ``(T^p, B, u1^p)``, the dynamics' leg constants (``dynamics.LC_*`` order) and
#: the screw friction angle ``phi = atan mu^b`` [rad].
LEG_COLUMN_NAMES = (
    'T_x', 'T_y', 'T_z', 'B_x', 'B_y', 'B_z', 'u1_x', 'u1_y', 'u1_z',
    'm_l', 'm_u', 'it', 'da', 'c_s', 'c_u', 'rod_k', 'rod_c', 'phi')

#: Layout of the constants vector :func:`pack_constants` builds (read by index below).
CONSTANT_NAMES = (
    'neutral_height_m', 'd_l', 'd_u', 'g', 'joint_friction', 'inv_reg',
    'mass', 'com_x', 'com_y', 'com_z',
    'I_xx', 'I_xy', 'I_xz', 'I_yx', 'I_yy', 'I_yz', 'I_zx', 'I_zy', 'I_zz',
    'k_t', 'm_r', 'v_reg', 'lam', 'r_b', 'screw_friction',
    'l_min', 'l_max', 'k_stop', 'c_stop', 'friction_passes')


_LEG_TABLES: 'weakref.WeakKeyDictionary[_plant.Platform, Array]' = weakref.WeakKeyDictionary()


def leg_table(platform: _plant.Platform) -> Array:
    """Per-leg data of the six legs as a (6, 18) array (columns :data:`LEG_COLUMN_NAMES`).

    Geometry ``(T^p, B, u1^p)`` (``kinematics._KinConstants``), then masses, inertias and
    joint friction lengths (``dynamics._DynConstants.leg_table``), then ``atan mu^b``: every
    per-leg parameter the compiled paths read, so an as-built platform with different legs
    runs the same compiled code. Built once per platform (the forward kinematics asks for it
    on every call) and read-only, as the compiled functions' one signature expects.
    """
    table = _LEG_TABLES.get(platform)
    if table is None:
        kc = _kin._kin_constants(platform)
        dc = _dyn._dyn_constants(platform)
        phi = np.broadcast_to(_plant._actuator_constants(platform).phi, (6,))
        table = np.ascontiguousarray(
            np.concatenate([kc.leg_table, dc.leg_table(), phi[:, None]], axis=1))
        assert table.shape == (6, len(LEG_COLUMN_NAMES))
        table.flags.writeable = False
        _LEG_TABLES[platform] = table
    return table


def pack_constants(platform: _plant.Platform, config: _plant.PlantConfig
                   ) -> Tuple[Array, Array]:
    """Platform, actuator and plant settings as ``(legs (6, 18), constants)`` float arrays."""
    kc = _kin._kin_constants(platform)
    dc = _dyn._dyn_constants(platform)
    ac = _plant._actuator_constants(platform)
    values = (kc.neutral_height_m, dc.d_l, dc.d_u, dc.g, float(dc.any_friction), dc.inv_reg,
              dc.mass) + dc.com + dc.inertia + (
              ac.k_t, ac.m_r, ac.v_reg, ac.lam, ac.r_b, float(ac.screw_friction),
              platform.min_length_m, platform.max_length_m,
              config.end_stop_stiffness_n_per_m, config.end_stop_damping_n_s_per_m,
              float(config.friction_passes))
    assert len(values) == len(CONSTANT_NAMES)
    return leg_table(platform), np.array(values, dtype=float)


# ------------------------------------------------------------------------------ glue

@njit(**_JIT)
def _solve6(A: Array, b: Array) -> Tuple[Array, bool]:
    """``A x = b`` for 6x6 ``A`` by LU with partial pivoting; ``ok`` False if singular."""
    a = A.copy()
    x = b.copy()
    n = 6
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big, p = abs(a[i, k]), i
        if not big > 1e-300:
            return x, False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            x[k], x[p] = x[p], x[k]
        piv = a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] / piv
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
                x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= a[k, j] * x[j]
        x[k] = s / a[k, k]
    return x, True


@njit(**_JIT)
def _gram(A: Array, w: Array) -> Array:
    """``A diag(w) A^T`` (loops: no BLAS in the compiled path, so no second thread pool)."""
    n, m = A.shape
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(m):
                s += A[i, k] * w[k] * A[j, k]
            out[i, j] = s
            out[j, i] = s
    return out


@njit(**_JIT)
def _mv(A: Array, x: Array) -> Array:
    """``A x``."""
    n, m = A.shape
    out = np.zeros(n)
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += A[i, k] * x[k]
        out[i] = s
    return out


@njit(**_JIT)
def _vm(x: Array, A: Array) -> Array:
    """``x^T A``."""
    n, m = A.shape
    out = np.zeros(m)
    for k in range(n):
        xk = x[k]
        for j in range(m):
            out[j] += xk * A[k, j]
    return out


@njit(**_JIT)
def _dirs(vel, w0: float, w1: float, w2: float, inv_reg: float):
    """``dynamics._dirs_kernel`` for one sample (its ``_regdir`` calls, compiled)."""
    out = []
    for i in range(6):
        wl0, wl1, wl2 = vel[i][11], vel[i][12], vel[i][13]
        out.append(_regdir(wl0, wl1, wl2, inv_reg, math.sqrt, math.tanh, _maximum)
                   + _regdir(wl0 - w0, wl1 - w1, wl2 - w2, inv_reg, math.sqrt, math.tanh,
                             _maximum))
    return out


@njit(**_JIT)
def _condition6(A: Array) -> float:
    """2-norm condition number of a 6x6 matrix (``np.linalg.cond``), inf if singular.

    One-sided Jacobi (Hestenes): plane rotations make the columns orthogonal; the singular
    values are then their norms. No ``A^T A``, so small singular values keep full accuracy.
    """
    U = A.copy()
    n = 6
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
def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(**_JIT)
def _leg_parts(legs_arr: Array):
    """The leg table as the kernels' groups: geometry and leg constants per leg, plus the
    Kane mass-matrix weights (``dynamics._DynConstants.weights``: per leg, ``6 c + leg``) and
    the spin-inertia differences. Built once per RK4 step, not per evaluation."""
    legs = [(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]) for r in legs_arr]
    legc = [(r[9], r[10], r[11], r[12], r[13], r[14], r[15], r[16]) for r in legs_arr]
    weights = np.empty(54)
    for i in range(6):
        for q in range(3):
            weights[6 * q + i] = legs_arr[i, 9]
            weights[18 + 6 * q + i] = legs_arr[i, 10]
            weights[36 + 6 * q + i] = legs_arr[i, 11]
    return legs, legc, weights, legs_arr[:, 12].copy()


@njit(**_JIT)
def _evaluate(x: Array, currents: Array, legs_arr: Array, c: Array
              ) -> Tuple[Array, Array, Array, Array, Array, bool]:
    """State derivative (12,) at ``x`` for limited ``currents``; screw, stop forces, l, l'.

    One sample of ``dynamics._exact_state`` followed by ``plant_dynamics._plant_solve``.
    """
    legs, legc, weights, da = _leg_parts(legs_arr)
    return _evaluate_parts(x, currents, legs_arr, legs, legc, weights, da, c)


@njit(**_JIT)
def _evaluate_parts(x: Array, currents: Array, legs_arr: Array, legs, legc, weights: Array,
                    da: Array, c: Array) -> Tuple[Array, Array, Array, Array, Array, bool]:
    """:func:`_evaluate` with the leg groups of :func:`_leg_parts` already built."""
    zh, d_l, d_u, g = c[0], c[1], c[2], c[3]
    joint_friction, inv_reg = c[4] > 0.0, c[5]
    dc = _PlatformConstants((c[7], c[8], c[9]),
                            (c[10], c[11], c[12], c[13], c[14], c[15], c[16], c[17], c[18]),
                            c[6], g)
    k_t, m_r, v_reg, lam, r_b = c[19], c[20], c[21], c[22], c[23]
    screw_friction = c[24] > 0.0
    l_min, l_max, k_stop, c_stop = c[25], c[26], c[27], c[28]
    passes = int(c[29])

    # --- kinematics at (pose, twist), zero platform acceleration
    R = _rotation_entries(x[3], x[4], x[5])
    pose = _ujoint_kernel(R, _length_kernel(R, x[0], x[1], x[2] + zh, legs, math.sqrt), legs,
                          math.sqrt)
    w0, w1, w2 = x[9], x[10], x[11]
    vel = _velocity_kernel(pose, x[6], x[7], x[8], w0, w1, w2)
    acc = _accel_kernel(pose, vel, w0, w1, w2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ang = _angular_kernel(pose, vel, acc, w0, w1, w2, 0.0, 0.0, 0.0)

    # --- partial velocities: the velocity kernel at the six unit twists
    Y = np.zeros((6, 54))            # rows: unit twists; [v_lower, v_upper, w_leg], 6 c + leg
    Ysp = np.zeros((6, 6))           # leg spin
    Jt = np.zeros((6, 6))            # J_l^T: l' per unit twist (rows) and leg (columns)
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1.0
        vk = _velocity_kernel(pose, e[0], e[1], e[2], e[3], e[4], e[5])
        for i in range(6):
            v = vk[i]
            Y[k, i], Y[k, 6 + i], Y[k, 12 + i] = d_l * v[7], d_l * v[8], d_l * v[9]
            Y[k, 18 + i] = v[3] - d_u * v[7]
            Y[k, 24 + i] = v[4] - d_u * v[8]
            Y[k, 30 + i] = v[5] - d_u * v[9]
            Y[k, 36 + i], Y[k, 42 + i], Y[k, 48 + i] = v[11], v[12], v[13]
            Ysp[k, i] = v[10]
            Jt[k, i] = v[6]

    # --- mass matrix and bias of the legs and of the top assembly
    M = _gram(Y, weights) + _gram(Ysp, da)
    acc0 = _rest_accels_kernel(pose, acc, ang, d_l, d_u)
    loads0 = _loads_kernel(pose, vel, acc0, None, legc, g)
    G = np.empty(54)
    for i in range(6):
        for q in range(9):
            G[6 * q + i] = loads0[i][q]
    h = _mv(Y, G)
    Mp, hp = _platform_kernel(R, w0, w1, w2, dc)
    for i in range(6):
        h[i] += hp[i]
        for j in range(6):
            M[i, j] += Mp[i][j]
    dirs = _dirs(vel, w0, w1, w2, inv_reg)
    l = np.empty(6)
    ldot = np.empty(6)
    lddot0 = np.empty(6)
    for i in range(6):
        l[i], ldot[i], lddot0[i] = pose[i][6], vel[i][6], acc[i][3]

    # --- forward dynamics with the screw's power-flow sign and joint friction (_plant_solve)
    f_stop = _end_stop_kernel(l, ldot, l_min, l_max, k_stop, c_stop)
    torque = k_t * currents
    if not (joint_friction or screw_friction):
        passes = 1
    drive = torque - m_r * lddot0
    t_net = drive.copy()
    q_fric = np.zeros(6)
    torques = [(0.0, 0.0, 0.0, 0.0, 0.0, 0.0) for _ in range(6)]
    spin_sign = np.tanh(ldot / v_reg)
    accel = np.zeros(6)
    f_screw = np.zeros(6)
    ok = True
    for p in range(passes):
        k_sigma = np.empty(6)
        for i in range(6):
            k_sigma[i] = 1.0 / (r_b * math.tan(lam + _sgn(t_net[i]) * spin_sign[i]
                                               * legs_arr[i, 17]))
        m_tot = M + _gram(Jt, k_sigma * m_r)
        base = _mv(Jt, k_sigma * drive + f_stop) - h
        accel, ok = _solve6(m_tot, base + q_fric)
        if not ok:
            break
        lddot = _vm(accel, Jt) + lddot0
        t_net = torque - m_r * lddot
        f_screw = k_sigma * t_net
        if joint_friction and p < passes - 1:
            d = _vm(accel, Y)
            delta = [(d[i], d[6 + i], d[12 + i], d[18 + i], d[24 + i], d[30 + i], d[36 + i],
                      d[42 + i], d[48 + i]) for i in range(6)]
            loads = _loads_kernel(pose, vel, acc0, delta, legc, g)
            reactions = _reactions_kernel(pose, loads, f_screw + f_stop, torques, d_l, d_u)
            torques = _friction_kernel(reactions, dirs, legc, math.sqrt)
            # Q_fric = J_w^T (tau_S + tau_U) - [0; sum tau_U]  (dynamics._friction_q)
            T = np.empty(18)
            for i in range(6):
                tq = torques[i]
                T[i], T[6 + i], T[12 + i] = tq[0] + tq[3], tq[1] + tq[4], tq[2] + tq[5]
            q_fric = _mv(Y[:, 36:54], T)
            for i in range(6):
                q_fric[3] -= torques[i][3]
                q_fric[4] -= torques[i][4]
                q_fric[5] -= torques[i][5]
    xdot = np.empty(12)
    xdot[0], xdot[1], xdot[2] = x[6], x[7], x[8]
    xdot[3], xdot[4], xdot[5] = _euler_rates_kernel(x[4], x[5], w0, w1, w2)
    xdot[6:] = accel
    return xdot, f_screw, f_stop, l, ldot, ok


@njit(**_JIT)
def _rk4(x: Array, currents: Array, h: float, substeps: int, legs: Array, c: Array
         ) -> Tuple[Array, bool]:
    """``substeps`` classical RK4 steps of ``h`` with the currents held (PlantModel.step)."""
    p = _leg_parts(legs)              # (geometry groups, leg constants, weights, da)
    for _ in range(substeps):
        k1, _, _, _, _, ok1 = _evaluate_parts(x, currents, legs, p[0], p[1], p[2], p[3], c)
        k2, _, _, _, _, ok2 = _evaluate_parts(x + (0.5 * h) * k1, currents, legs, p[0], p[1],
                                              p[2], p[3], c)
        k3, _, _, _, _, ok3 = _evaluate_parts(x + (0.5 * h) * k2, currents, legs, p[0], p[1],
                                              p[2], p[3], c)
        k4, _, _, _, _, ok4 = _evaluate_parts(x + h * k3, currents, legs, p[0], p[1], p[2],
                                              p[3], c)
        if not (ok1 and ok2 and ok3 and ok4):
            return x, False
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x, True


def evaluate(x: Array, currents: Array, legs: Array, constants: Array
             ) -> Tuple[Array, Array, Array, Array, Array, bool]:
    """``(xdot, screw force, end-stop force, l, l', ok)`` at state ``x`` (12,) [SI]."""
    return _evaluate(x, currents, legs, constants)


def rk4(x: Array, currents: Array, h_s: float, substeps: int, legs: Array, constants: Array
        ) -> Tuple[Array, bool]:
    """New state after ``substeps`` RK4 steps of ``h_s`` [s]; ``ok`` False if singular."""
    return _rk4(x, currents, h_s, substeps, legs, constants)


# ------------------------------------------------------------------ forward kinematics

_FK_OK, _FK_NOT_CONVERGED, _FK_SINGULAR = FK_OK, FK_NOT_CONVERGED, FK_SINGULAR


@njit(**_JIT)
def _jacobian_and_lengths(P: Array, legs: Array, zh: float) -> Tuple[Array, Array]:
    """Leg Jacobian (6, 6) rows ``[n, r x n]`` and lengths (6,) at pose ``P`` (6,)."""
    R = _rotation_entries(P[3], P[4], P[5])
    rows = [(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]) for r in legs]
    groups = _length_kernel(R, P[0], P[1], P[2] + zh, rows, math.sqrt)
    J = np.empty((6, 6))
    lengths = np.empty(6)
    for i in range(6):
        row = _jacobian_rows(groups[i])
        for j in range(6):
            J[i, j] = row[j]
        lengths[i] = groups[i][6]
    return J, lengths


@njit(**_JIT)
def _fk_newton(L: Array, P: Array, legs: Array, zh: float, tol_m: float, max_iterations: int,
               max_step_m: float, max_step_rad: float
               ) -> Tuple[Array, Array, int, float, int]:
    """Newton-Raphson of ``forward_kinematics._forward_one``: ``(pose, J, iterations,
    residual, status)``, the same step limiting, backtracking and stall detection."""
    J, lb = _jacobian_and_lengths(P, legs, zh)
    f = lb - L
    res = np.max(np.abs(f))
    residual, it_done, code = res, 0, _FK_OK
    if res > tol_m:
        converged_or_stopped = False
        for it in range(1, max_iterations + 1):
            # J in pose-rate coordinates: J[:, 3:] E(rpy), E = [Rz Ry e_x, Rz e_y, e_z]
            cb, cg = math.cos(P[4]), math.cos(P[5])
            sb, sg = math.sin(P[4]), math.sin(P[5])
            Jp = J.copy()
            for i in range(6):
                a, b, c = J[i, 3], J[i, 4], J[i, 5]
                Jp[i, 3] = a * (cg * cb) + b * (sg * cb) + c * -sb
                Jp[i, 4] = a * -sg + b * cg
                Jp[i, 5] = c
            step, ok = _solve6(Jp, -f)
            if not ok:
                code = _FK_SINGULAR
                converged_or_stopped = True
                break
            scale = min(1.0, min(max_step_m / max(np.max(np.abs(step[:3])), 1e-300),
                                 max_step_rad / max(np.max(np.abs(step[3:])), 1e-300)))
            step = step * scale
            trial = P + step
            Jt, lt = _jacobian_and_lengths(trial, legs, zh)
            f_try = lt - L
            res_try = np.max(np.abs(f_try))
            for _ in range(8):
                if res_try < res or not res_try > tol_m:
                    break
                step = step * 0.5
                trial = P + step
                Jt, lt = _jacobian_and_lengths(trial, legs, zh)
                f_try = lt - L
                res_try = np.max(np.abs(f_try))
            P, J, it_done, residual = trial, Jt, it, res_try
            if res_try <= tol_m:
                converged_or_stopped = True
                break
            if not res_try < res:                   # cannot reduce the residual: no solution
                code = _FK_NOT_CONVERGED
                converged_or_stopped = True
                break
            f, res = f_try, res_try
        if not converged_or_stopped:
            code = _FK_NOT_CONVERGED
    return P, J, it_done, residual, code


def fk_newton(lengths_m: Array, initial_pose: Array, legs: Array, neutral_height_m: float,
              tol_m: float, max_iterations: int, max_step_m: float, max_step_rad: float
              ) -> Tuple[Array, Array, int, float, int]:
    """Compiled forward-kinematics iteration for one sample (see :func:`_fk_newton`)."""
    return _fk_newton(lengths_m, initial_pose, legs, neutral_height_m, tol_m,
                      int(max_iterations), max_step_m, max_step_rad)


# ------------------------------------------------------------------------- feedforward

#: Models :func:`feedforward` computes compiled (``exact`` stays on the interpreted path).
FEEDFORWARD_MODELS = ('none', 'rigid', 'enhanced', 'enhanced_paper')

# Duck-typed stand-ins for ``dynamics._DynConstants`` (what ``_enhanced_kernel`` and
# ``_platform_kernel`` read) and ``params.ActuatorParams`` (what ``actuator._torque`` reads).
# Per-leg values (masses, friction, screw friction angle) come from the leg table.
_DynamicsConstants = namedtuple('_DynamicsConstants', (
    'g', 'l_l', 'l_u', 'any_friction', 'inv_reg', 'com', 'inertia', 'mass'))
_ActuatorConstants = namedtuple('_ActuatorConstants', (
    'screw_lead_m', 'screw_radius_m', 'regularisation_velocity_m_s', 'rotor_inertia_kg_m2',
    'screw_inertia_kg_m2'))

#: Layout of the vector :func:`pack_feedforward_constants` builds (read by index below).
FEEDFORWARD_CONSTANT_NAMES = (
    'neutral_height_m', 'g', 'l_l', 'l_u', 'joint_friction', 'inv_reg', 'com_x', 'com_y',
    'com_z', 'I_xx', 'I_xy', 'I_xz', 'I_yx', 'I_yy', 'I_yz', 'I_zx', 'I_zy', 'I_zz', 'mass',
    'screw_lead_m', 'screw_radius_m', 'regularisation_velocity_m_s', 'rotor_inertia_kg_m2',
    'screw_inertia_kg_m2', 'torque_constant_nm_per_a')


def pack_feedforward_constants(platform: _plant.Platform) -> Array:
    """Constants of :func:`feedforward` as one float vector (:data:`FEEDFORWARD_CONSTANT_NAMES`).

    The per-leg ones are in :func:`leg_table`.
    """
    dc = _dyn._dyn_constants(platform)
    a = platform.actuator
    values = ((platform.neutral_height_m, dc.g, dc.l_l, dc.l_u, float(dc.any_friction),
               dc.inv_reg) + dc.com + dc.inertia
              + (dc.mass, a.screw_lead_m, a.screw_radius_m, a.regularisation_velocity_m_s,
                 a.rotor_inertia_kg_m2, a.screw_inertia_kg_m2, a.torque_constant_nm_per_a))
    assert len(values) == len(FEEDFORWARD_CONSTANT_NAMES)
    return np.array(values, dtype=float)


@njit(**_JIT)
def _enhanced_solve(pose, vel, acc, w0: float, w1: float, w2: float, W: Array, dc, legc,
                    paper: bool) -> Tuple[Array, bool]:
    """One sample of ``dynamics._enhanced_solve``: ``F`` [N] and ``ok`` (False if singular)."""
    friction = dc.any_friction
    dirs = _dirs(vel, w0, w1, w2, dc.inv_reg)
    legs = _enhanced_kernel(pose, vel, acc, w0, w1, w2, dc, legc, paper, None, dirs)
    L = np.empty((6, 26))
    for i in range(6):
        for k in range(26):
            L[i, k] = legs[i][k]
    S = L.sum(axis=0)
    lax, bua = L[:, 24].copy(), L[:, 25].copy()
    F, ok = _solve6(L[:, 12:18].T.copy(), W - S[18:24])             # without friction
    if not ok:
        return F, False
    if friction:
        F, ok = _solve6(L[:, 0:6].T.copy(), W - S[6:12])
        if not ok:
            return F, False
        compressive = np.min(F) >= max(np.max(-lax), np.max(bua))
        if not compressive:
            s_b = np.ones(6)
            s_t = np.ones(6)
            for _ in range(6):
                nb = np.where(F + lax >= 0.0, 1.0, -1.0)
                nt = np.where(F - bua >= 0.0, 1.0, -1.0)
                if np.array_equal(nb, s_b) and np.array_equal(nt, s_t):
                    break
                s_b, s_t = nb, nt
                signs = [(s_b[i], s_t[i]) for i in range(6)]
                legs = _enhanced_kernel(pose, vel, acc, w0, w1, w2, dc, legc, paper, signs,
                                        dirs)
                for i in range(6):
                    for k in range(12):
                        L[i, k] = legs[i][k]
                F, ok = _solve6(L[:, 0:6].T.copy(), W - L[:, 6:12].sum(axis=0))
                if not ok:
                    return F, False
    return F, True


@njit(**_JIT)
def _feedforward(P: Array, V: Array, A: Array, legs_arr: Array, c: Array, model: int
                 ) -> Tuple[Array, Array, Array, Array, Array, float, Array, Array, bool]:
    """IK levels, Jacobian, axial force and motor current of one demanded sample.

    ``model`` indexes :data:`FEEDFORWARD_MODELS`. Returns ``(lengths, rates, accels,
    spin_accels, J, cond(J), force, current, ok)``: the two parts below (the controller's step
    calls them separately) and the condition number.
    """
    lengths, rates, accels, spin = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    force, current = np.empty(6), np.empty(6)
    J = np.empty((6, 6))
    R, pose, vel, acc = _ff_kinematics(P, V, A, legs_arr, c[0], lengths, rates, accels, spin, J)
    ok = _ff_forces(R, pose, vel, acc, V, A, legs_arr, c, model, J, rates, accels, spin, force,
                    current)
    return lengths, rates, accels, spin, J, _condition6(J), force, current, ok


def feedforward(pose: Array, twist: Array, accel: Array, legs: Array, constants: Array,
                model: int
                ) -> Tuple[Array, Array, Array, Array, Array, float, Array, Array, bool]:
    """Compiled :func:`_feedforward` (checked float arrays (6,))."""
    return _feedforward(pose, twist, accel, legs, constants, model)


_LOADED = False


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
    fk_newton(np.full(6, 1.0), np.zeros(6), legs, consts[0], 1e-12, 30, 0.1, 0.2)
    condition6(np.eye(6))
    ffc = pack_feedforward_constants(platform)
    for model in range(len(FEEDFORWARD_MODELS)):
        feedforward(np.zeros(6), np.zeros(6), np.zeros(6), legs, ffc, model)
        feedforward_into(np.zeros(6), np.zeros(6), np.zeros(6), legs, ffc, model,
                         np.zeros((6, 6)), np.zeros((6, 6)))
    _LOADED = True
    return time.perf_counter() - t0


def ensure_loaded(platform: _plant.Platform) -> None:
    """:func:`warm_up` once per process."""
    if not _LOADED:
        warm_up(platform)


# ------------------------------------------- feedforward in two parts (the controller step)
#
# ``_feedforward`` above is the kinematics, the forces and the condition number in one call
# (the public ``feedforward()``, which returns them all). The controller's compiled step
# (``stewart_control._compiled_step``) needs the parts: the kinematics first (the stroke check
# rejects a demand before any dynamics), the forces only for the demand it uses, the
# condition number only where it decides or is published. The two functions below are the same
# kernel calls in the same order as ``_feedforward``, so the results are bit-identical
# (``test_feedforward.py::test_feedforward_parts_equal_feedforward``); they write into the
# caller's arrays instead of allocating the results.

@njit(**_JIT)
def _ff_kinematics(P: Array, V: Array, A: Array, legs_arr: Array, zh: float,
                   lengths: Array, rates: Array, accels: Array, spin: Array, J: Array):
    """IK levels of one demanded sample into ``lengths, rates, accels, spin`` (6,) and the leg
    Jacobian ``J`` (6, 6); returns the kernel groups ``(R, pose, vel, acc)`` for
    :func:`_ff_forces`."""
    legs = [(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]) for r in legs_arr]
    R = _rotation_entries(P[3], P[4], P[5])
    pose = _ujoint_kernel(R, _length_kernel(R, P[0], P[1], P[2] + zh, legs, math.sqrt), legs,
                          math.sqrt)
    w0, w1, w2 = V[3], V[4], V[5]
    vel = _velocity_kernel(pose, V[0], V[1], V[2], w0, w1, w2)
    acc = _accel_kernel(pose, vel, w0, w1, w2, A[0], A[1], A[2], A[3], A[4], A[5])
    ang = _angular_kernel(pose, vel, acc, w0, w1, w2, A[3], A[4], A[5])
    for i in range(6):
        lengths[i], rates[i], accels[i], spin[i] = pose[i][6], vel[i][6], acc[i][3], ang[i][0]
        row = _jacobian_rows(pose[i])
        for j in range(6):
            J[i, j] = row[j]
    return R, pose, vel, acc


@njit(**_JIT)
def _ff_forces(R, pose, vel, acc, V: Array, A: Array, legs_arr: Array, c: Array, model: int,
               J: Array, rates: Array, accels: Array, spin: Array, force: Array,
               current: Array) -> bool:
    """Axial force and motor current of one demanded sample for the groups of
    :func:`_ff_kinematics`, into ``force, current``; False (and zeros) if a 6x6 system is
    singular. ``model`` indexes :data:`FEEDFORWARD_MODELS` (0: zeros). Per-leg masses,
    friction and screw friction angles come from the leg table."""
    for i in range(6):
        force[i] = 0.0
        current[i] = 0.0
    if model < 1:
        return True
    dc = _DynamicsConstants(c[1], c[2], c[3], c[4] > 0.0, c[5], (c[6], c[7], c[8]),
                            (c[9], c[10], c[11], c[12], c[13], c[14], c[15], c[16], c[17]),
                            c[18])
    act = _ActuatorConstants(c[19], c[20], c[21], c[22], c[23])
    k_t = c[24]
    legc = [(r[9], r[10], r[11], r[12], r[13], r[14], r[15], r[16]) for r in legs_arr]
    phi = legs_arr[:, 17].copy()
    w0, w1, w2 = V[3], V[4], V[5]
    # Platform wrench W = M_p accel + h_p (eqs 28, 30; dynamics.platform_wrench)
    Mp, hp = _platform_kernel(R, w0, w1, w2, dc)
    W = np.empty(6)
    for i in range(6):
        s = hp[i]
        for j in range(6):
            s += Mp[i][j] * A[j]
        W[i] = s
    if model == 1:
        f, ok = _solve6(J.T.copy(), W)
    else:
        f, ok = _enhanced_solve(pose, vel, acc, w0, w1, w2, W, dc, legc, model == 3)
    if not ok:
        return False
    cur = _torque(act, phi, f, rates, accels, spin) / k_t
    for i in range(6):
        force[i] = f[i]
        current[i] = cur[i]
    return True


@njit(**_JIT)
def _feedforward_into(P: Array, V: Array, A: Array, legs_arr: Array, c: Array, model: int,
                      out: Array, J: Array) -> bool:
    R, pose, vel, acc = _ff_kinematics(P, V, A, legs_arr, c[0], out[0], out[1], out[2],
                                       out[3], J)
    return _ff_forces(R, pose, vel, acc, V, A, legs_arr, c, model, J, out[1], out[2], out[3],
                      out[4], out[5])


def feedforward_into(pose: Array, twist: Array, accel: Array, legs: Array, constants: Array,
                     model: int, out: Array, jacobian: Array) -> bool:
    """:func:`feedforward` without the condition number, into preallocated arrays.

    ``out`` (6, 6) float rows: lengths [m], rates [m/s], accelerations [m/s^2], leg spin
    accelerations [rad/s^2], axial forces [N], motor currents [A]; ``jacobian`` (6, 6). Returns
    False (forces and currents zero) if the model's 6x6 system is singular.
    """
    return _feedforward_into(pose, twist, accel, legs, constants, model, out, jacobian)
