"""The controller step compiled with numba: one call per 1 ms step, no Python objects.

:class:`stewart_control.controller.Controller` keeps its state and its outputs in a few
preallocated float arrays (layout below) and calls :func:`step` once per control step; the
function validates the inputs, checks the demand, runs the feedforward (the model's compiled
kernels), the pose estimate (forward kinematics), the coupling compensation, the PID of eq 33
(:func:`stewart_control.pid.pid_leg`, the same function the interpreted :class:`~.pid.PID`
runs) and the saturation, and returns an integer of event bits. Everything rare (event texts,
exceptions, the interpreted ``exact`` feedforward between :func:`demand_phase` and
:func:`feedback_phase`) is left to the caller, which looks at the bits only when they are
not zero.

The order of operations is that of the interpreted controller it replaced (kept in the
history, ``git show 7937ae9:src/stewart_control/stewart_control/controller.py``), so the
commands agree with it to rounding (``test/control/test_compiled_step.py``, and bit-identical
with ``NUMBA_DISABLE_JIT=1``, the same functions in CPython). No ``fastmath``; IEEE
division (``error_model='numpy'``, as ``stewart_model._compiled``).

Jacobian condition numbers (docs/CONTROLLER.md, "Condition number"): the exact 2-norm
condition (one-sided Jacobi, ~2.5 us) is computed only where it decides or is published. A
demand is accepted, and a forward-kinematics solution is not singular, when
``cond(J) <= limit``; ``cond(J) <= ||J||_F ||J^-1||_F`` (one Gauss-Jordan inverse, ~0.3 us)
decides that without the exact value whenever the bound is below ``(1 - 1e-6) limit``, which
is the case away from singularities; otherwise the exact value decides, so the decisions are
the interpreted controller's. The estimate's condition is computed on ``monitor`` steps.
"""
from __future__ import annotations

import math
import time
from typing import Literal, TypedDict

import numpy as np
from numba import njit, types

from stewart_model import kernels as _mc
from stewart_model.rotations import wrap_angle

from .pid import pid_leg


class _JitOptions(TypedDict):
    """The keyword arguments of every ``njit`` here (typed, so that ``njit(**_JIT)`` checks)."""

    cache: bool
    nogil: bool
    error_model: Literal['python', 'numpy']


_JIT: _JitOptions = {'cache': True, 'nogil': True, 'error_model': 'numpy'}

_pid_leg = njit(pid_leg, **_JIT)

# ------------------------------------------------------------------------------ layout
# Scalars ``s`` (float64): state, then per-step outputs.
(S_T_LAST, S_HAVE_T, S_HELD, S_HELD_MODEL, S_REF, S_LEGS, S_LEGS_T, S_EST_VALID, S_FK_RAN,
 S_FK_CONV, S_FK_IT, S_FK_RES, S_FK_COND, S_EP_DEMAND, S_EP_LEGS, S_EP_STALE, S_EP_FK,
 S_EP_FF, S_SAT_EVENTS, S_REJECTED, S_LAST_SAT,
 S_T_S, S_DT, S_PREV_T, S_DEMAND_VALID, S_FRESH, S_COND_OUT, S_REJ_CODE, S_REJ_LEG,
 S_REJ_VALUE, S_USED_HELD, S_NEED_FF, S_FF_FAIL, N_SCALARS) = range(34)
#: Scalars that :func:`reset` leaves alone (counters since construction).
COUNTERS = (S_SAT_EVENTS, S_REJECTED)
# Rows ``r`` (R, 6) float64: state rows, then outputs and scratch.
(R_INTEG, R_TASK, R_HELD_POSE, R_REF_POSE, R_MASK, R_LEGS_L, R_LEGS_V, R_EST, R_H_LEN,
 R_H_RATE, R_H_FORCE, R_H_CUR,
 R_TOTAL, R_FF, R_FB, R_DEM_L, R_DEM_V, R_DEM_F, R_DL, R_DELTA, R_U_POSE, R_U_TWIST,
 R_U_ACCEL, R_RATES, R_ACC, R_SPIN, R_E, R_ED, R_DV, R_ERR, R_TWIST_EST,
 R_FK_WORK) = range(32)
# Scratch rows: the forward kinematics' work vectors, lengths at the estimate.
R_LEN_WORK = R_FK_WORK + _mc.FK_VECTORS
N_ROWS = R_LEN_WORK + 1
N_STATE_ROWS = R_TOTAL
# Matrices ``m`` (M, 6, 6): Jacobian of the demand used, of the held demand, of the last
# forward-kinematics iterate; two work matrices; the forward kinematics' work matrices.
M_JD, M_HELD_J, M_FK_J, M_W1, M_W2, M_FK_WORK = range(6)
N_MATS = M_FK_WORK + _mc.FK_MATRICES
# The feedforward's scratch ``w`` (_mc.FF_SCRATCH_ROWS, _mc.FF_SCRATCH_COLUMNS): kinematics
# groups and solve work, rewritten in every step (owned here so the step allocates nothing).
# Flags ``f`` (F, 6) bool.
F_SAT, F_COMP, N_FLAGS = range(3)
# Configuration vector ``c`` (float64), built by the controller from ControllerConfig.
(C_KP, C_KI, C_KD, C_ILIM, C_COMP_ON, C_COMP_ALL, C_THR_M, C_THR_RAD, C_KTP, C_KTI, C_LIM_M,
 C_LIM_RAD, C_TIMEOUT, C_STALE_ZERO, C_NOMINAL_DT, C_LO, C_HI, C_COND_LIMIT, C_FK_TOL,
 C_FK_MAXIT, C_CURRENT_LIMIT, C_MODEL, C_FK_STEP_M, C_FK_STEP_RAD, C_FK_SINGULAR,
 N_CONFIG) = range(26)
#: Model code of the ``exact`` feedforward (computed by the caller, between the phases).
MODEL_EXACT = len(_mc.COMPILED_MODELS)

# Event bits of the return value: episode start = bit, episode end = bit << 1.
EV_TIME_BACK = 1
EV_DEMAND = 2
EV_LEGS = 8
EV_STALE = 32
EV_FK = 128
EV_FF = 512
# Errors (the caller raises InvalidInputError, as PID.update did): dt, e, e', c^(f).
ERR_DT = 2048
ERR_E = 4096
ERR_ED = 8192
ERR_OFF = 16384
ERRORS = ERR_DT | ERR_E | ERR_ED | ERR_OFF
# Why a demand was rejected (S_REJ_CODE).
REJ_NONE, REJ_NON_FINITE, REJ_STROKE, REJ_CONDITION = range(4)

#: Accept by the Frobenius bound only below this fraction of the limit (rounding margin).
BOUND_MARGIN = 1.0 - 1e-6


# ----------------------------------------------------------------------------- helpers

@njit(**_JIT)
def _finite6(x) -> bool:
    if x.shape[0] != 6:
        return False
    for i in range(6):
        if not math.isfinite(x[i]):
            return False
    return True


# The one wrap (stewart_model.rotations), compiled for the step.
_wrap = njit(**_JIT)(wrap_angle)


@njit(**_JIT)
def _clip(x: float, limit: float) -> float:
    """``np.clip(x, -limit, limit)`` for finite x."""
    return min(max(x, -limit), limit)


@njit(**_JIT)
def _episode(s, key: int, active: bool, bit: int) -> int:
    """Episode flag ``s[key]``: ``bit`` when it starts, ``bit << 1`` when it ends."""
    was = s[key] != 0.0
    s[key] = 1.0 if active else 0.0
    if active and not was:
        return bit
    if was and not active:
        return bit << 1
    return 0


@njit(**_JIT)
def _frobenius_bound(J, w1, w2) -> float:
    """Bound the condition number: ``||J||_F ||J^-1||_F >= cond_2(J)``.

    By Gauss-Jordan with partial pivoting in the work matrices ``w1, w2``; inf if singular
    or not finite.
    """
    norm = 0.0
    for i in range(6):
        for j in range(6):
            v = J[i, j]
            if not math.isfinite(v):
                return math.inf
            norm += v * v
            w1[i, j] = v
            w2[i, j] = 1.0 if i == j else 0.0
    for k in range(6):
        p = k
        big = abs(w1[k, k])
        for i in range(k + 1, 6):
            if abs(w1[i, k]) > big:
                big, p = abs(w1[i, k]), i
        if not big > 1e-300:
            return math.inf
        if p != k:
            for j in range(6):
                w1[k, j], w1[p, j] = w1[p, j], w1[k, j]
                w2[k, j], w2[p, j] = w2[p, j], w2[k, j]
        inv = 1.0 / w1[k, k]
        for j in range(6):
            w1[k, j] *= inv
            w2[k, j] *= inv
        for i in range(6):
            if i != k:
                f = w1[i, k]
                if f != 0.0:
                    for j in range(6):
                        w1[i, j] -= f * w1[k, j]
                        w2[i, j] -= f * w2[k, j]
    inv_norm = 0.0
    for i in range(6):
        for j in range(6):
            inv_norm += w2[i, j] * w2[i, j]
    return math.sqrt(norm) * math.sqrt(inv_norm)


@njit(**_JIT)
def _condition_ok(J, limit: float, w1, w2):
    """Return ``(cond(J) <= limit, cond(J) or NaN when the bound decided)``.

    The decision is exactly as with the condition number itself (module docstring).
    """
    if _frobenius_bound(J, w1, w2) <= BOUND_MARGIN * limit:
        return True, math.nan
    cond = _mc.condition6_into(J, w1)
    return cond <= limit, cond


@njit(**_JIT)
def _solve_into(A, b, w, x) -> bool:
    """Solve ``A x = b`` (6x6, partial pivoting, the work matrix ``w``).

    False on an exactly zero pivot (where LAPACK's ``gesv`` reports a singular matrix).
    """
    for i in range(6):
        x[i] = b[i]
        for j in range(6):
            w[i, j] = A[i, j]
    for k in range(6):
        p = k
        big = abs(w[k, k])
        for i in range(k + 1, 6):
            if abs(w[i, k]) > big:
                big, p = abs(w[i, k]), i
        if big == 0.0:
            return False
        if p != k:
            for j in range(6):
                w[k, j], w[p, j] = w[p, j], w[k, j]
            x[k], x[p] = x[p], x[k]
        piv = w[k, k]
        for i in range(k + 1, 6):
            f = w[i, k] / piv
            if f != 0.0:
                for j in range(k + 1, 6):
                    w[i, j] -= f * w[k, j]
                x[i] -= f * x[k]
    for k in range(5, -1, -1):
        acc = x[k]
        for j in range(k + 1, 6):
            acc -= w[k, j] * x[j]
        x[k] = acc / w[k, k]
    return True


@njit(**_JIT)
def _reset(s, r, m) -> None:
    """Forget all state except the counters (Controller.reset)."""
    sat, rej = s[S_SAT_EVENTS], s[S_REJECTED]
    s[:] = 0.0
    s[S_SAT_EVENTS], s[S_REJECTED] = sat, rej
    s[S_HELD_MODEL] = -1.0
    s[S_FK_RES] = math.nan
    s[S_FK_COND] = math.nan
    s[S_COND_OUT] = math.nan
    r[:N_STATE_ROWS] = 0.0
    m[M_FK_J] = math.nan


# ------------------------------------------------------------------------------ phases

@njit(**_JIT)
def _demand_phase(t_s: float, pose, twist, accel, have_demand: bool, legs_tab, ffc, c, s, r,
                  m, w, compute_forces: bool) -> int:
    """Run the demand phase of a step; return event bits.

    Time, the demand check and the demand used, its kinematics and (``compute_forces``) its
    feedforward.
    """
    ev = 0
    if s[S_HAVE_T] != 0.0 and t_s < s[S_T_LAST]:
        previous = s[S_T_LAST]
        _reset(s, r, m)
        s[S_PREV_T] = previous
        ev |= EV_TIME_BACK
    dt_s = c[C_NOMINAL_DT] if s[S_HAVE_T] == 0.0 else t_s - s[S_T_LAST]
    s[S_T_LAST] = t_s
    s[S_HAVE_T] = 1.0
    s[S_T_S] = t_s
    s[S_DT] = dt_s
    model = int(c[C_MODEL])
    zh = ffc[0]
    s[S_NEED_FF] = 0.0
    s[S_FF_FAIL] = 0.0
    s[S_USED_HELD] = 0.0

    # ---- demand: finite, within the strokes, away from singularities
    valid = False
    rej = REJ_NONE
    if have_demand:
        if not (_finite6(pose) and _finite6(twist) and _finite6(accel)):
            rej = REJ_NON_FINITE
        else:
            R = _mc.ff_kinematics(pose, twist, accel, legs_tab, zh, r[R_DEM_L], r[R_RATES],
                                   r[R_ACC], r[R_SPIN], m[M_JD], w)
            lengths = r[R_DEM_L]
            for j in range(6):
                if lengths[j] < c[C_LO] or lengths[j] > c[C_HI]:
                    rej = REJ_STROKE
                    s[S_REJ_LEG] = j
                    s[S_REJ_VALUE] = lengths[j]
                    break
            if rej == REJ_NONE:
                ok, cond = _condition_ok(m[M_JD], c[C_COND_LIMIT], m[M_W1], m[M_W2])
                if not ok:
                    rej = REJ_CONDITION
                    s[S_REJ_VALUE] = cond
            if rej == REJ_NONE:
                valid = True
                for j in range(6):
                    r[R_U_POSE, j] = pose[j]
                    r[R_U_TWIST, j] = twist[j]
                    r[R_U_ACCEL, j] = accel[j]
                    r[R_HELD_POSE, j] = pose[j]
                s[S_HELD] = 1.0
                s[S_HELD_MODEL] = -1.0
                s[S_NEED_FF] = 1.0
                if compute_forces:
                    if not _mc.ff_forces(R, w, twist, accel, legs_tab, ffc, model, m[M_JD],
                                          r[R_RATES], r[R_ACC], r[R_SPIN], r[R_DEM_F],
                                          r[R_FF]):
                        s[S_FF_FAIL] = 1.0
    s[S_REJ_CODE] = rej
    s[S_DEMAND_VALID] = 1.0 if valid else 0.0
    if have_demand and not valid:
        s[S_REJECTED] += 1.0
    ev |= _episode(s, S_EP_DEMAND, have_demand and not valid, EV_DEMAND)

    # ---- otherwise the last valid pose at rest (neutral if none), its feedforward cached
    if not valid:
        s[S_USED_HELD] = 1.0
        if s[S_HELD] == 0.0:
            r[R_HELD_POSE] = 0.0
            s[S_HELD] = 1.0
        for j in range(6):
            r[R_U_POSE, j] = r[R_HELD_POSE, j]
            r[R_U_TWIST, j] = 0.0
            r[R_U_ACCEL, j] = 0.0
        if s[S_HELD_MODEL] == model:
            for j in range(6):
                r[R_DEM_L, j] = r[R_H_LEN, j]
                r[R_RATES, j] = r[R_H_RATE, j]
                r[R_DEM_F, j] = r[R_H_FORCE, j]
                r[R_FF, j] = r[R_H_CUR, j]
                for k in range(6):
                    m[M_JD, j, k] = m[M_HELD_J, j, k]
        else:
            s[S_NEED_FF] = 1.0
            V, A = r[R_U_TWIST], r[R_U_ACCEL]
            R = _mc.ff_kinematics(r[R_U_POSE], V, A, legs_tab, zh, r[R_DEM_L], r[R_RATES],
                                   r[R_ACC], r[R_SPIN], m[M_JD], w)
            if compute_forces:
                if not _mc.ff_forces(R, w, V, A, legs_tab, ffc, model, m[M_JD], r[R_RATES],
                                      r[R_ACC], r[R_SPIN], r[R_DEM_F], r[R_FF]):
                    s[S_FF_FAIL] = 1.0
    if s[S_REF] == 0.0:
        r[R_REF_POSE] = r[R_U_POSE]
        s[S_REF] = 1.0
    return ev


@njit(**_JIT)
def _feedback_phase(t_s: float, length, velocity, have_legs: bool, monitor: bool, legs_tab,
                    ffc, c, s, r, m, f) -> int:
    """Legs, pose estimate, compensation, PID (eq 33) and saturation (eq 32); event bits."""
    ev = 0
    model = int(c[C_MODEL])
    dt_s = s[S_DT]
    limit = c[C_CURRENT_LIMIT]
    if s[S_USED_HELD] != 0.0 and s[S_NEED_FF] != 0.0 and s[S_FF_FAIL] == 0.0:
        for j in range(6):                        # cache the held feedforward
            r[R_H_LEN, j] = r[R_DEM_L, j]
            r[R_H_RATE, j] = r[R_RATES, j]
            r[R_H_FORCE, j] = r[R_DEM_F, j]
            r[R_H_CUR, j] = r[R_FF, j]
            for k in range(6):
                m[M_HELD_J, j, k] = m[M_JD, j, k]
        s[S_HELD_MODEL] = model

    # ---- legs: a finite measurement is taken; otherwise the last one while fresh
    if have_legs:
        legs_ok = _finite6(length) and _finite6(velocity)
        ev |= _episode(s, S_EP_LEGS, not legs_ok, EV_LEGS)
        if legs_ok:
            for j in range(6):
                r[R_LEGS_L, j] = length[j]
                r[R_LEGS_V, j] = velocity[j]
            s[S_LEGS] = 1.0
            s[S_LEGS_T] = t_s
    fresh = s[S_LEGS] != 0.0 and t_s - s[S_LEGS_T] <= c[C_TIMEOUT]
    s[S_FRESH] = 1.0 if fresh else 0.0
    ev |= _episode(s, S_EP_STALE, not fresh, EV_STALE)

    # ---- pose estimate: forward kinematics of the measured lengths, warm-started
    if s[S_LEGS] != 0.0 and have_legs and fresh:
        it, residual, code = _mc.fk_newton_into(
            r[R_LEGS_L], r[R_EST], legs_tab, ffc[0], c[C_FK_TOL], int(c[C_FK_MAXIT]),
            c[C_FK_STEP_M], c[C_FK_STEP_RAD], r[R_FK_WORK:R_FK_WORK + _mc.FK_VECTORS],
            m[M_FK_WORK:M_FK_WORK + _mc.FK_MATRICES])
        P, J = r[R_FK_WORK], m[M_FK_WORK]
        finite = True
        for i in range(6):
            for k in range(6):
                m[M_FK_J, i, k] = J[i, k]
                if not math.isfinite(J[i, k]):
                    finite = False
        cond = math.nan
        conv = code == _mc.FK_OK
        if not finite:
            conv = False
        elif conv or monitor:
            ok, cond = _condition_ok(J, c[C_FK_SINGULAR], m[M_W1], m[M_W2])
            if monitor and math.isnan(cond):
                cond = _mc.condition6_into(J, m[M_W1])
            conv = conv and ok
        if conv:
            r[R_EST] = P
            s[S_EST_VALID] = 1.0
        s[S_FK_RAN] = 1.0
        s[S_FK_CONV] = 1.0 if conv else 0.0
        s[S_FK_IT] = it
        s[S_FK_RES] = residual
        s[S_FK_COND] = cond
        ev |= _episode(s, S_EP_FK, not conv, EV_FK)
    if monitor:
        if math.isnan(s[S_FK_COND]) and s[S_FK_RAN] != 0.0:
            finite = True
            for i in range(6):
                for k in range(6):
                    if not math.isfinite(m[M_FK_J, i, k]):
                        finite = False
            if finite:
                s[S_FK_COND] = _mc.condition6_into(m[M_FK_J], m[M_W1])
        s[S_COND_OUT] = s[S_FK_COND]
    else:
        s[S_COND_OUT] = math.nan

    # ---- feedforward of the demand used (computed in the demand phase)
    ev |= _episode(s, S_EP_FF, s[S_FF_FAIL] != 0.0, EV_FF)

    # ---- coupling compensation: task-space PI on the undemanded DOFs
    pose_d, twist_d = r[R_U_POSE], r[R_U_TWIST]
    for j in range(6):
        thr = c[C_THR_M] if j < 3 else c[C_THR_RAD]
        moved = abs(pose_d[j] - r[R_REF_POSE, j])
        if j >= 3:
            moved = abs(_wrap(moved))
        if moved > thr or abs(twist_d[j]) > thr:
            r[R_MASK, j] = 1.0
    dl, dv, delta = r[R_DL], r[R_DV], r[R_DELTA]
    dl[:] = 0.0
    dv[:] = 0.0
    delta[:] = 0.0
    f[F_COMP] = False
    if c[C_COMP_ON] != 0.0 and fresh and s[S_EST_VALID] != 0.0:
        err = r[R_ERR]
        est = r[R_EST]
        for j in range(6):
            f[F_COMP, j] = c[C_COMP_ALL] != 0.0 or r[R_MASK, j] == 0.0
            e = pose_d[j] - est[j]
            if j >= 3:
                e = _wrap(e)
            err[j] = e if f[F_COMP, j] else 0.0
        task = r[R_TASK]
        # Conditional integration again: hold while any leg saturated in the last step.
        integrate = s[S_FK_CONV] != 0.0 and s[S_LAST_SAT] == 0.0
        for j in range(6):
            lim = c[C_LIM_M] if j < 3 else c[C_LIM_RAD]
            if integrate:
                task[j] = _clip(task[j] + c[C_KTI] * err[j] * dt_s, lim)
            if not f[F_COMP, j]:
                task[j] = 0.0
            delta[j] = _clip(c[C_KTP] * err[j] + task[j], lim)
        # dl = J(pose_d) diag(I, E(rpy_d)) delta, E = [Rz Ry e_x, Rz e_y, e_z]
        jd = m[M_JD]
        cb, cg = math.cos(pose_d[4]), math.cos(pose_d[5])
        sb, sg = math.sin(pose_d[4]), math.sin(pose_d[5])
        e00, e10, e20, e01, e11 = cg * cb, sg * cb, -sb, -sg, cg
        for i in range(6):
            a, b, cc = jd[i, 3], jd[i, 4], jd[i, 5]
            col3 = a * e00 + b * e10 + cc * e20
            col4 = a * e01 + b * e11
            acc = jd[i, 0] * delta[0]
            acc += jd[i, 1] * delta[1]
            acc += jd[i, 2] * delta[2]
            acc += col3 * delta[3]
            acc += col4 * delta[4]
            acc += cc * delta[5]
            dl[i] = acc
        # Same gain on the twist error (keeps the leg loop's damping): nu = k_p,task (V_d - V)
        # with V = J(pose_est)^-1 v the twist the encoders see.
        if s[S_FK_CONV] != 0.0:
            j_est = m[M_FK_J]                       # the last solve converged: J at the estimate
        else:
            j_est = m[M_FK_WORK]                    # J at the last estimate, computed here
            _mc.jacobian_lengths_into(est, legs_tab, ffc[0], j_est, r[R_LEN_WORK])
        twist_est = r[R_TWIST_EST]
        if not _solve_into(j_est, r[R_LEGS_V], m[M_W1], twist_est):
            twist_est[:] = twist_d
        nu = r[R_ERR]                               # err is not needed any more
        for j in range(6):
            nu[j] = c[C_KTP] * (twist_d[j] - twist_est[j]) if f[F_COMP, j] else 0.0
        for i in range(6):
            acc = 0.0
            for k in range(6):
                acc += jd[i, k] * nu[k]
            dv[i] = acc
    elif c[C_COMP_ON] == 0.0:
        r[R_TASK] = 0.0

    # ---- feedback (eq 33) and saturation (eq 32)
    ff, fb = r[R_FF], r[R_FB]
    if fresh:
        e, ed = r[R_E], r[R_ED]
        for i in range(6):
            e[i] = r[R_DEM_L, i] + dl[i] - r[R_LEGS_L, i]
            ed[i] = r[R_RATES, i] + dv[i] - r[R_LEGS_V, i]
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            return ev | ERR_DT
        if not _finite6(e):
            return ev | ERR_E
        if not _finite6(ed):
            return ev | ERR_ED
        if not _finite6(ff):
            return ev | ERR_OFF
        for i in range(6):
            p, integral, d, _ = _pid_leg(e[i], ed[i], ff[i], dt_s, r[R_INTEG, i], c[C_KP],
                                         c[C_KI], c[C_KD], c[C_ILIM], limit)
            r[R_INTEG, i] = integral
            fb[i] = p + integral + d
    else:
        fb[:] = 0.0
        if c[C_STALE_ZERO] != 0.0:
            ff[:] = 0.0
    any_sat = False
    for i in range(6):
        raw = ff[i] + fb[i]
        r[R_TOTAL, i] = _clip(raw, limit)
        sat = abs(raw) > limit
        f[F_SAT, i] = sat
        any_sat = any_sat or sat
    s[S_LAST_SAT] = 1.0 if any_sat else 0.0
    if any_sat:
        s[S_SAT_EVENTS] += 1.0
    valid = s[S_DEMAND_VALID] != 0.0
    for i in range(6):
        r[R_DEM_V, i] = r[R_RATES, i] if valid else 0.0
    return ev


# -------------------------------------------------------------------------- entry points
# Explicit signatures: compiled (or loaded from numba's cache) at import, and any other
# argument type is a TypeError instead of a compilation of seconds in the middle of a run.
# Inputs: any 1-D float64 array (read-only and strided ones too).
_IN = types.Array(types.float64, 1, 'A', readonly=True)
_RO1 = types.Array(types.float64, 1, 'C', readonly=True)
_RO2 = types.Array(types.float64, 2, 'C', readonly=True)
_S = types.float64[::1]
_R = types.float64[:, ::1]
_M = types.float64[:, :, ::1]
_F = types.boolean[:, ::1]
_f8, _b1, _i8 = types.float64, types.boolean, types.int64


@njit(_i8(_f8, _IN, _IN, _IN, _IN, _IN, _b1, _b1, _b1, _RO2, _RO1, _RO1, _S, _R, _M, _F, _R),
      **_JIT)
def _step(t_s, pose, twist, accel, length, velocity, have_demand, have_legs, monitor,
          legs_tab, ffc, c, s, r, m, f, w):
    ev = _demand_phase(t_s, pose, twist, accel, have_demand, legs_tab, ffc, c, s, r, m, w,
                       True)
    return ev | _feedback_phase(t_s, length, velocity, have_legs, monitor, legs_tab, ffc, c,
                                s, r, m, f)


@njit(_i8(_f8, _IN, _IN, _IN, _b1, _RO2, _RO1, _RO1, _S, _R, _M, _R), **_JIT)
def _demand_only(t_s, pose, twist, accel, have_demand, legs_tab, ffc, c, s, r, m, w):
    return _demand_phase(t_s, pose, twist, accel, have_demand, legs_tab, ffc, c, s, r, m, w,
                         False)


@njit(_i8(_f8, _IN, _IN, _b1, _b1, _RO2, _RO1, _RO1, _S, _R, _M, _F), **_JIT)
def _feedback_only(t_s, length, velocity, have_legs, monitor, legs_tab, ffc, c, s, r, m, f):
    return _feedback_phase(t_s, length, velocity, have_legs, monitor, legs_tab, ffc, c, s, r,
                           m, f)


@njit(types.void(_S, _R, _M), **_JIT)
def _reset_entry(s, r, m):
    _reset(s, r, m)


#: One control step for the ``none``/``rigid``/``enhanced``/``enhanced_paper`` models:
#: ``step(t_s, pose, twist, accel, length_m, velocity_m_s, have_demand, have_legs, monitor,
#: leg_table, ff_constants, config, s, r, m, f, w) -> event bits``.
step = _step
#: The same in two parts, the ``exact`` feedforward computed in between by the caller
#: (``S_NEED_FF`` set: the forces and currents of ``R_U_POSE/R_U_TWIST/R_U_ACCEL`` into
#: ``R_DEM_F``, ``R_FF``, or ``S_FF_FAIL``).
demand_phase = _demand_only
feedback_phase = _feedback_only
reset = _reset_entry


def new_state():
    """Fresh ``(s, r, m, f, w)`` arrays, reset (``w``: the feedforward's scratch)."""
    s = np.zeros(N_SCALARS)
    r = np.zeros((N_ROWS, 6))
    m = np.zeros((N_MATS, 6, 6))
    f = np.zeros((N_FLAGS, 6), dtype=bool)
    w = np.zeros((_mc.FF_SCRATCH_ROWS, _mc.FF_SCRATCH_COLUMNS))
    reset(s, r, m)
    return s, r, m, f, w


def warm_up() -> float:
    """Load (or compile) the entry points by running each once; returns the seconds."""
    from stewart_model import default_platform
    t0 = time.perf_counter()
    platform = default_platform()
    legs = _mc.leg_table(platform)
    ffc = _mc.pack_feedforward_constants(platform)
    c = np.zeros(N_CONFIG)
    c[C_NOMINAL_DT], c[C_HI], c[C_COND_LIMIT], c[C_FK_TOL], c[C_FK_MAXIT] = 1e-3, 9.0, 1e2, \
        1e-10, 30
    c[C_CURRENT_LIMIT], c[C_FK_STEP_M], c[C_FK_STEP_RAD], c[C_FK_SINGULAR] = 30.0, 0.1, 0.2, 1e6
    z = np.zeros(6)
    s, r, m, f, w = new_state()
    lengths = platform.neutral_lengths_m.astype(float)
    step(0.0, z, z, z, lengths, z, True, True, True, legs, ffc, c, s, r, m, f, w)
    demand_phase(1e-3, z, z, z, True, legs, ffc, c, s, r, m, w)
    feedback_phase(1e-3, lengths, z, True, False, legs, ffc, c, s, r, m, f)
    return time.perf_counter() - t0
