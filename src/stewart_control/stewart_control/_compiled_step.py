"""The controller step compiled with numba: one call per 1 ms step, no Python objects.

:class:`stewart_control.controller.Controller` keeps its configuration, state, outputs and
scratch in four records (numpy structured arrays of one element, whose fields numba compiles
to fixed offsets; the layouts :data:`CONFIG`, :data:`STATE`, :data:`OUTPUT`, :data:`SCRATCH`
below) and calls :func:`step` once per control step. The step is a sequence of phases a
reader can name, each a function below:

1. :func:`_check_time` -- a step back in time resets the controller; the step's ``dt``;
2. :func:`_accept_demand` (:func:`_check_demand`) -- a finite demand within the strokes and
   away from singularities is used, with its kinematics and feedforward;
3. :func:`_hold_demand` -- otherwise the last valid pose at rest, its feedforward cached;
4. :func:`_accept_legs` -- a finite measurement (encoder offsets subtracted) is taken; the
   last one is used while fresh;
5. :func:`_estimate_pose` (:func:`_monitor_condition`) -- forward kinematics of the
   measured lengths, warm-started, and its Jacobian condition where asked;
6. :func:`_update_demanded` -- which DOFs the demand has moved;
7. :func:`_compensate` (:func:`_task_correction`, :func:`_length_correction`,
   :func:`_twist_correction`) -- the task-space PI on the undemanded DOFs;
8. :func:`_pid_and_saturate` -- the PID of eq 33 (:func:`stewart_control.pid.pid_leg`, the
   same function the interpreted :class:`~.pid.PID` runs) and the saturation of eq 32.

Every feedforward model is compiled, ``exact`` too (the model's
``kernels.exact_into``, whose state terms at the demand are kept in the scratch). It returns
an integer of event bits. Everything rare (event texts, exceptions) is left to the caller,
which looks at the bits only when they are not zero.

The order of operations is that of the interpreted controller it replaced (kept in the
history, ``git show 7937ae9:src/stewart_control/stewart_control/controller.py``), so the
commands agree with it to rounding (``test/control/test_compiled_step.py``, and bit-identical
with ``NUMBA_DISABLE_JIT=1``, the same functions in CPython). No ``fastmath``; IEEE
division (``error_model='numpy'``, as ``stewart_model.kernels``).

Jacobian condition numbers (docs/CONTROLLER.md, "Condition number"): the exact 2-norm
condition (one-sided Jacobi, ~2.5 us) is computed only where it decides or is published. A
demand is accepted, and a forward-kinematics solution is not singular, when
``cond(J) <= limit``; ``cond(J) <= ||J||_F ||J^-1||_F`` (one Gauss-Jordan inverse, ~0.3 us)
decides that without the exact value whenever the bound is below ``(1 - 1e-6) limit``, which
is the case away from singularities; otherwise the exact value decides, so the decisions are
the interpreted controller's. The estimate's condition is computed on ``monitor`` steps.
"""
from __future__ import annotations

import dataclasses
import inspect
import math
import time
from typing import Any, Literal, NamedTuple, TypedDict

import numba
import numpy as np
from numba import njit, types

from stewart_model import kernels
from stewart_model.forward_kinematics import forward_kinematics
from stewart_model.geometry import Platform
from stewart_model.rotations import euler_rate_entries, euler_rates_kernel, wrap_angle

from .config import FEEDFORWARD_MODELS, ControllerConfig, field_kinds
from .pid import pid_leg


class _JitOptions(TypedDict):
    """The keyword arguments of every ``njit`` here (typed, so that ``njit(**_JIT)`` checks)."""

    cache: bool
    nogil: bool
    error_model: Literal['python', 'numpy']


_JIT: _JitOptions = {'cache': True, 'nogil': True, 'error_model': 'numpy'}
#: NUMBA_DISABLE_JIT: the same functions run in CPython (numba.config sets it at import).
_JIT_DISABLED = bool(getattr(numba.config, 'DISABLE_JIT'))

_pid_leg = njit(pid_leg, **_JIT)

# ------------------------------------------------------------------------------ records
_F6 = ('f8', (6,))
_M6 = ('f8', (6, 6))
_FLAGS6 = ('u1', (6,))       # numba has no nested bool arrays: 0/1 bytes, seen as bool views


def _record(fields: list) -> np.dtype:
    return np.dtype([(name, *spec) if isinstance(spec, tuple) else (name, spec)
                     for name, spec in fields], align=True)


#: What the compiled step needs besides ControllerConfig's own fields: the stroke bounds of
#: the demand check, the motor limit, the forward kinematics' step limits (its defaults),
#: and the encoder zero offsets of the platform the controller believes in
#: (:func:`derived_config`).
DERIVED_CONFIG = [
    ('demand_min_length_m', 'f8'), ('demand_max_length_m', 'f8'), ('current_limit_a', 'f8'),
    ('fk_max_step_m', 'f8'), ('fk_max_step_rad', 'f8'),
    ('encoder_offsets_m', _F6), ('has_encoder_offsets', '?'),
]
_KIND_CODES = {bool: '?', int: 'i8', float: 'f8', str: 'i8'}   # a text: its choice's index
#: The configuration record: every ControllerConfig field under its own name, then
#: :data:`DERIVED_CONFIG`.
CONFIG = _record([(name, _KIND_CODES[kind]) for name, kind in field_kinds().items()]
                 + DERIVED_CONFIG)

#: The state a step leaves for the next one; :func:`reset` blanks it but for the counters.
STATE = _record([
    ('t_last_s', 'f8'), ('have_t', '?'),
    # the last valid demand (held at rest when a demand is rejected) and its feedforward
    ('held', '?'), ('held_pose', _F6), ('held_ff_model', 'i8'), ('held_length_m', _F6),
    ('held_rate_m_s', _F6), ('held_force_n', _F6), ('held_current_a', _F6),
    ('held_jacobian', _M6),
    # the first demand since the reset, and the DOFs the demand has moved from it (0/1)
    ('reference_set', '?'), ('reference_pose', _F6), ('demanded', _FLAGS6),
    ('integral_a', _F6), ('task_integral', _F6),
    # the last valid leg measurement, offsets subtracted
    ('legs_valid', '?'), ('legs_t_s', 'f8'), ('legs_length_m', _F6), ('legs_velocity_m_s', _F6),
    # the pose estimate and its last solve
    ('estimate', _F6), ('estimate_valid', '?'), ('fk_ran', '?'), ('fk_converged', '?'),
    ('fk_iterations', 'i8'), ('fk_residual_m', 'f8'), ('fk_condition', 'f8'),
    ('fk_jacobian', _M6),
    # episodes in progress (each reported once, at its start and at its end)
    ('episode_demand', '?'), ('episode_legs', '?'), ('episode_stale', '?'),
    ('episode_fk', '?'), ('episode_ff', '?'),
    ('last_saturated', '?'),
    # counters since construction (kept by reset)
    ('saturation_events', 'i8'), ('rejected_demands', 'i8'),
])

#: What one step produced (StepOutput's views), and the inputs of its event texts.
OUTPUT = _record([
    ('t_s', 'f8'), ('dt_s', 'f8'), ('previous_t_s', 'f8'),
    ('demand_valid', '?'), ('legs_fresh', '?'), ('estimate_condition', 'f8'),
    ('reject_code', 'i8'), ('reject_leg', 'i8'), ('reject_value', 'f8'),
    # the demand used is the held one; its feedforward is still to compute; it failed
    ('used_held', '?'), ('need_feedforward', '?'), ('feedforward_failed', '?'),
    # kernels.ID_OK, ID_SINGULAR or ID_NOT_CONVERGED (the exact model's fixed point)
    ('feedforward_status', 'i8'),
    ('total_a', _F6), ('feedforward_a', _F6), ('feedback_a', _F6), ('saturated', _FLAGS6),
    # the demand used, its kinematics and feedforward forces
    ('demand_pose', _F6), ('demand_twist', _F6), ('demand_accel', _F6),
    ('demanded_length_m', _F6), ('leg_rate_m_s', _F6), ('leg_accel_m_s2', _F6),
    ('spin_accel_rad_s2', _F6), ('demand_jacobian', _M6), ('demanded_force_n', _F6),
    ('demanded_velocity_m_s', _F6),
    # coupling compensation: delta, dl, dv, and the DOFs it acted on (0/1)
    ('pose_correction', _F6), ('length_correction_m', _F6),
    ('velocity_correction_m_s', _F6), ('compensated', _FLAGS6),
    # the PID's inputs
    ('error_m', _F6), ('error_rate_m_s', _F6),
])

#: Work arrays, rewritten where used (owned here so that the step allocates nothing).
SCRATCH = _record([
    ('corrected_length_m', _F6), ('pose_rates', _F6), ('task_error', _F6),
    ('twist_estimate', _F6),
    ('twist_correction', _F6), ('lengths_at_estimate', _F6),
    ('fk_vectors', ('f8', (kernels.FK_VECTORS, 6))),
    ('fk_matrices', ('f8', (kernels.FK_MATRICES, 6, 6))),
    ('work1', _M6), ('work2', _M6), ('solve_work', ('f8', (7, 6))),
    ('feedforward', ('f8', (kernels.FF_SCRATCH_ROWS, kernels.FF_SCRATCH_COLUMNS))),
    # the exact model's state terms at the demand (kept: a held demand reuses them)
    ('exact_workspace', ('f8', (kernels.WORKSPACE_ROWS, kernels.WORKSPACE_COLUMNS))),
])

#: Model code of the ``exact`` feedforward (the model's exact inverse dynamics, compiled);
#: the others are their index in the model's compiled list.
MODEL_EXACT = FEEDFORWARD_MODELS.index('exact')
assert FEEDFORWARD_MODELS[:MODEL_EXACT] == kernels.COMPILED_MODELS
# The codes of the text settings the step tests (their index among the choices).
_ALL_DOFS = 1
_STALE_ZERO = 1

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
# Why a demand was rejected (OUTPUT.reject_code).
REJ_NONE, REJ_NON_FINITE, REJ_STROKE, REJ_CONDITION = range(4)

#: Accept by the Frobenius bound only below this fraction of the limit (rounding margin).
BOUND_MARGIN = 1.0 - 1e-6


def new_record(dtype: np.dtype) -> np.ndarray:
    """Return a zero record of ``dtype``: a structured array of one element.

    Under ``NUMBA_DISABLE_JIT`` (the same functions run in CPython) a ``np.recarray``, whose
    elements read and write fields as attributes as numba's records do; compiled, a plain
    array (an ndarray subclass takes numba's slow dispatch path, ~4x the call's cost).
    """
    a = np.zeros(1, dtype)
    return a.view(np.recarray) if _JIT_DISABLED else a


def _blank(dtype: np.dtype, nan_fields: tuple, **values: float) -> np.ndarray:
    a = new_record(dtype)
    for name in nan_fields:
        a[name] = math.nan
    for name, value in values.items():
        a[name] = value
    a.flags.writeable = False
    return a


# What a reset leaves (frozen into the compiled code): zeros, but no feedforward cached and
# no last solve's residual, condition or Jacobian.
_STATE_BLANK = _blank(STATE, ('fk_residual_m', 'fk_condition', 'fk_jacobian'),
                      held_ff_model=-1)
_OUTPUT_BLANK = _blank(OUTPUT, ('estimate_condition',))
# Rotation entries where a demand has none (not finite: no kinematics).
_NO_ROTATION = (0.0,) * 9


# ----------------------------------------------------------------------------- helpers

@njit(**_JIT)
def _finite6(x) -> bool:
    if x.shape[0] != 6:
        return False
    for i in range(6):
        if not math.isfinite(x[i]):
            return False
    return True


@njit(**_JIT)
def _finite66(a) -> bool:
    for i in range(6):
        for k in range(6):
            if not math.isfinite(a[i, k]):
                return False
    return True


# The one wrap (stewart_model.rotations), compiled for the step.
_wrap = njit(**_JIT)(wrap_angle)


@njit(**_JIT)
def _neutral_height(ffc) -> float:
    """Return the packed platform's neutral height [m] (``kernels.platform_record``)."""
    return kernels.platform_record(ffc).neutral_height_m


@njit(**_JIT)
def _clip(x: float, limit: float) -> float:
    """``np.clip(x, -limit, limit)``: the model's one clip (``kernels.clip``)."""
    return kernels.clip(x, -limit, limit)


@njit(**_JIT)
def _episode(was: bool, active: bool, bit: int) -> int:
    """Event bits of an episode flag going from ``was`` to ``active``.

    ``bit`` when it starts, ``bit << 1`` when it ends, 0 otherwise.
    """
    if active and not was:
        return bit
    if was and not active:
        return bit << 1
    return 0


@njit(**_JIT)
def _copy6(src, dst) -> None:
    for i in range(6):
        dst[i] = src[i]


@njit(**_JIT)
def _copy66(src, dst) -> None:
    for i in range(6):
        for k in range(6):
            dst[i, k] = src[i, k]


@njit(**_JIT)
def _condition_ok(J, limit: float, w1, w2):
    """Return ``(cond(J) <= limit, cond(J) or NaN when the bound decided)``.

    The decision is exactly as with the condition number itself (module docstring).
    """
    if kernels.frobenius_condition6_into(J, w1, w2) <= BOUND_MARGIN * limit:
        return True, math.nan
    cond = kernels.condition6_into(J, w1)
    return cond <= limit, cond


# The one Euler-rate map (stewart_model.rotations), compiled for the step.
_euler_entries = njit(**_JIT)(euler_rate_entries)
_euler_rates = njit(**_JIT)(euler_rates_kernel)


@njit(**_JIT)
def _reset(state, output) -> None:
    """Forget all state but the counters, and this step's outputs (Controller.reset)."""
    st = state[0]
    saturation_events, rejected_demands = st.saturation_events, st.rejected_demands
    state[0] = _STATE_BLANK[0]
    output[0] = _OUTPUT_BLANK[0]
    st.saturation_events, st.rejected_demands = saturation_events, rejected_demands


# ------------------------------------------------------------------------ demand phases

@njit(**_JIT)
def _check_time(t_s: float, cfg, state, output) -> int:
    """Reset the controller on a step back in time; set the step's time and ``dt``."""
    st, out = state[0], output[0]
    ev = 0
    if st.have_t and t_s < st.t_last_s:
        previous = st.t_last_s
        _reset(state, output)
        out.previous_t_s = previous
        ev |= EV_TIME_BACK
    dt_s = cfg.nominal_dt_s if not st.have_t else t_s - st.t_last_s
    st.t_last_s = t_s
    st.have_t = True
    out.t_s = t_s
    out.dt_s = dt_s
    out.need_feedforward = False
    out.feedforward_failed = False
    out.feedforward_status = kernels.ID_OK
    out.used_held = False
    return ev


@njit(**_JIT)
def _check_demand(pose, twist, accel, legs, ffc, cfg, out, sc):
    """Return why the demand is rejected (``REJ_*``) and its rotation entries.

    Finite, every leg within the strokes, the Jacobian's condition within the limit; its
    kinematics into ``out`` (rotation zeros when it is not finite).
    """
    if not (_finite6(pose) and _finite6(twist) and _finite6(accel)):
        return REJ_NON_FINITE, _NO_ROTATION
    R = kernels.ff_kinematics(pose, twist, accel, legs, _neutral_height(ffc),
                              out.demanded_length_m, out.leg_rate_m_s, out.leg_accel_m_s2,
                              out.spin_accel_rad_s2, out.demand_jacobian, sc.feedforward)
    lengths = out.demanded_length_m
    for j in range(6):
        if lengths[j] < cfg.demand_min_length_m or lengths[j] > cfg.demand_max_length_m:
            out.reject_leg = j
            out.reject_value = lengths[j]
            return REJ_STROKE, R
    ok, cond = _condition_ok(out.demand_jacobian, cfg.demand_condition_limit, sc.work1,
                             sc.work2)
    if not ok:
        out.reject_value = cond
        return REJ_CONDITION, R
    return REJ_NONE, R


@njit(**_JIT)
def _demand_forces(R, twist, accel, legs, ffc, cfg, out, sc) -> None:
    """Feedforward forces and currents of the demand used, from its kinematics (``R``).

    ``exact``: the model's exact inverse dynamics of the demand used (``kernels.exact_into``,
    the joint-friction fixed point), its currents leg by leg from the demand's leg motion.
    On a failure both are zero and ``feedforward_status`` says why.
    """
    if cfg.feedforward_model == MODEL_EXACT:
        status = kernels.exact_into(out.demand_pose, out.demand_twist, out.demand_accel, legs,
                                    ffc, sc.exact_workspace, out.demanded_force_n)
        if status == kernels.ID_OK:
            kernels.ff_currents(ffc, legs, out.demanded_force_n, out.leg_rate_m_s,
                                out.leg_accel_m_s2, out.spin_accel_rad_s2, out.feedforward_a)
    elif kernels.ff_forces(R, sc.feedforward, twist, accel, legs, ffc, cfg.feedforward_model,
                           out.demand_jacobian, out.leg_rate_m_s, out.leg_accel_m_s2,
                           out.spin_accel_rad_s2, out.demanded_force_n, out.feedforward_a):
        status = kernels.ID_OK
    else:
        status = kernels.ID_SINGULAR
    out.feedforward_status = status
    if status != kernels.ID_OK:
        for i in range(6):
            out.demanded_force_n[i] = 0.0
            out.feedforward_a[i] = 0.0
        out.feedforward_failed = True


@njit(**_JIT)
def _accept_demand(pose, twist, accel, have_demand: bool, legs, ffc, cfg, st, out, sc) -> int:
    """Use the demand if it is valid (held from now on); its feedforward; event bits."""
    rej, R = REJ_NONE, _NO_ROTATION
    if have_demand:
        rej, R = _check_demand(pose, twist, accel, legs, ffc, cfg, out, sc)
    valid = have_demand and rej == REJ_NONE
    if valid:
        _copy6(pose, out.demand_pose)
        _copy6(twist, out.demand_twist)
        _copy6(accel, out.demand_accel)
        _copy6(pose, st.held_pose)
        st.held = True
        st.held_ff_model = -1
        out.need_feedforward = True
        _demand_forces(R, twist, accel, legs, ffc, cfg, out, sc)
    out.reject_code = rej
    out.demand_valid = valid
    if have_demand and not valid:
        st.rejected_demands += 1
    active = have_demand and not valid
    ev = _episode(st.episode_demand, active, EV_DEMAND)
    st.episode_demand = active
    return ev


@njit(**_JIT)
def _hold_demand(legs, ffc, cfg, st, out, sc) -> None:
    """Use the last valid pose at rest (neutral if none); its feedforward, cached per model."""
    out.used_held = True
    if not st.held:
        st.held_pose[:] = 0.0
        st.held = True
    for j in range(6):
        out.demand_pose[j] = st.held_pose[j]
        out.demand_twist[j] = 0.0
        out.demand_accel[j] = 0.0
    if st.held_ff_model == cfg.feedforward_model:
        _copy6(st.held_length_m, out.demanded_length_m)
        _copy6(st.held_rate_m_s, out.leg_rate_m_s)
        _copy6(st.held_force_n, out.demanded_force_n)
        _copy6(st.held_current_a, out.feedforward_a)
        _copy66(st.held_jacobian, out.demand_jacobian)
        return
    out.need_feedforward = True
    R = kernels.ff_kinematics(out.demand_pose, out.demand_twist, out.demand_accel, legs,
                           _neutral_height(ffc), out.demanded_length_m, out.leg_rate_m_s,
                           out.leg_accel_m_s2, out.spin_accel_rad_s2, out.demand_jacobian,
                           sc.feedforward)
    _demand_forces(R, out.demand_twist, out.demand_accel, legs, ffc, cfg, out, sc)


@njit(**_JIT)
def _demand_phase(t_s: float, pose, twist, accel, have_demand: bool, legs, ffc, cfg, state,
                  output, scratch) -> int:
    """Run the demand phases of a step; return event bits.

    Time, the demand check and the demand used, its kinematics and its feedforward.
    """
    ev = _check_time(t_s, cfg, state, output)
    st, out, sc = state[0], output[0], scratch[0]
    ev |= _accept_demand(pose, twist, accel, have_demand, legs, ffc, cfg, st, out, sc)
    if not out.demand_valid:
        _hold_demand(legs, ffc, cfg, st, out, sc)
    if not st.reference_set:
        _copy6(out.demand_pose, st.reference_pose)
        st.reference_set = True
    return ev


# ---------------------------------------------------------------------- feedback phases

@njit(**_JIT)
def _cache_held_feedforward(cfg, st, out) -> None:
    """Keep the held demand's feedforward, computed this step, for the steps that follow."""
    if out.used_held and out.need_feedforward and not out.feedforward_failed:
        _copy6(out.demanded_length_m, st.held_length_m)
        _copy6(out.leg_rate_m_s, st.held_rate_m_s)
        _copy6(out.demanded_force_n, st.held_force_n)
        _copy6(out.feedforward_a, st.held_current_a)
        _copy66(out.demand_jacobian, st.held_jacobian)
        st.held_ff_model = cfg.feedforward_model


@njit(**_JIT)
def _take_legs(t_s: float, length, velocity, st) -> bool:
    """Keep a finite measurement as the last valid one; False if it is not finite."""
    if not (_finite6(length) and _finite6(velocity)):
        return False
    _copy6(length, st.legs_length_m)
    _copy6(velocity, st.legs_velocity_m_s)
    st.legs_valid = True
    st.legs_t_s = t_s
    return True


@njit(**_JIT)
def _accept_legs(t_s: float, length, velocity, have_legs: bool, cfg, st, out, sc) -> int:
    """Take a finite measurement (encoder offsets subtracted); the legs' freshness; events."""
    ev = 0
    if have_legs:
        if cfg.has_encoder_offsets and length.shape[0] == 6:
            corrected = sc.corrected_length_m
            for j in range(6):
                corrected[j] = length[j] - cfg.encoder_offsets_m[j]
            ok = _take_legs(t_s, corrected, velocity, st)
        else:
            ok = _take_legs(t_s, length, velocity, st)
        ev |= _episode(st.episode_legs, not ok, EV_LEGS)
        st.episode_legs = not ok
    fresh = st.legs_valid and t_s - st.legs_t_s <= cfg.legstate_timeout_s
    out.legs_fresh = fresh
    ev |= _episode(st.episode_stale, not fresh, EV_STALE)
    st.episode_stale = not fresh
    return ev


@njit(**_JIT)
def _estimate_pose(have_legs: bool, monitor: bool, legs, ffc, cfg, st, out, sc) -> int:
    """Forward kinematics of fresh measured lengths, warm-started; event bits."""
    if not (st.legs_valid and have_legs and out.legs_fresh):
        return 0
    it, residual, code = kernels.fk_newton_into(
        st.legs_length_m, st.estimate, legs, _neutral_height(ffc), cfg.fk_tolerance_m,
        cfg.fk_max_iterations, cfg.fk_max_step_m, cfg.fk_max_step_rad, sc.fk_vectors,
        sc.fk_matrices)
    pose, jac = sc.fk_vectors[0], sc.fk_matrices[0]
    _copy66(jac, st.fk_jacobian)
    cond = math.nan
    converged = code == kernels.FK_OK
    if not _finite66(jac):
        converged = False
    elif converged or monitor:
        ok, cond = _condition_ok(jac, cfg.estimate_condition_limit, sc.work1, sc.work2)
        if monitor and math.isnan(cond):
            cond = kernels.condition6_into(jac, sc.work1)
        converged = converged and ok
    if converged:
        _copy6(pose, st.estimate)
        st.estimate_valid = True
    st.fk_ran = True
    st.fk_converged = converged
    st.fk_iterations = it
    st.fk_residual_m = residual
    st.fk_condition = cond
    ev = _episode(st.episode_fk, not converged, EV_FK)
    st.episode_fk = not converged
    return ev


@njit(**_JIT)
def _monitor_condition(monitor: bool, st, out, sc) -> None:
    """Publish the last solve's exact Jacobian condition on monitor steps (NaN otherwise)."""
    if not monitor:
        out.estimate_condition = math.nan
        return
    if math.isnan(st.fk_condition) and st.fk_ran and _finite66(st.fk_jacobian):
        st.fk_condition = kernels.condition6_into(st.fk_jacobian, sc.work1)
    out.estimate_condition = st.fk_condition


@njit(**_JIT)
def _pose_rates_into(pose, twist, rates) -> None:
    """Rates of the six pose coordinates: ``diag(I, E(rpy))^-1 twist`` (Euler-angle rates).

    The translational velocity, then the model's closed-form inverse of ``E``
    (:func:`stewart_model.rotations.euler_rates_kernel`); where E is singular (pitch at +-90
    deg, never inside the workspace) the world angular velocity itself.
    """
    for j in range(3):
        rates[j] = twist[j]
    if math.cos(pose[4]) == 0.0:
        for j in range(3, 6):
            rates[j] = twist[j]
        return
    rates[3], rates[4], rates[5] = _euler_rates(pose[4], pose[5], twist[3], twist[4], twist[5],
                                                math.cos, math.sin)


@njit(**_JIT)
def _update_demanded(cfg, st, out, sc) -> None:
    """Mark the DOFs the demand has moved from its first value, or moves now, as demanded.

    "Moves now": the rate of the pose coordinate (for roll, pitch, yaw the Euler-angle rate,
    not the world angular velocity: a pure roll at a yaw offset does not move the pitch).
    """
    pose_d, rates = out.demand_pose, sc.pose_rates
    _pose_rates_into(pose_d, out.demand_twist, rates)
    for j in range(6):
        thr = cfg.demanded_threshold_m if j < 3 else cfg.demanded_threshold_rad
        moved = abs(pose_d[j] - st.reference_pose[j])
        if j >= 3:
            moved = abs(_wrap(moved))
        if moved > thr or abs(rates[j]) > thr:
            st.demanded[j] = 1


@njit(**_JIT)
def _task_correction(cfg, st, out, sc) -> None:
    """Run the task-space PI: pose correction ``delta`` from the masked pose error."""
    pose_d, est, err = out.demand_pose, st.estimate, sc.task_error
    for j in range(6):
        compensated = cfg.compensation_dofs == _ALL_DOFS or st.demanded[j] == 0
        out.compensated[j] = 1 if compensated else 0
        e = pose_d[j] - est[j]
        if j >= 3:
            e = _wrap(e)
        err[j] = e if compensated else 0.0
    task, dt_s = st.task_integral, out.dt_s
    # Conditional integration again: hold while any leg saturated in the last step.
    integrate = st.fk_converged and not st.last_saturated
    for j in range(6):
        lim = cfg.task_correction_limit_m if j < 3 else cfg.task_correction_limit_rad
        if integrate:
            task[j] = _clip(task[j] + cfg.k_task_i_per_s * err[j] * dt_s, lim)
        if out.compensated[j] == 0:
            task[j] = 0.0
        out.pose_correction[j] = _clip(cfg.k_task_p * err[j] + task[j], lim)


@njit(**_JIT)
def _length_correction(out) -> None:
    """``dl = J(pose_d) diag(I, E(rpy_d)) delta`` (E: the Euler-rate matrix)."""
    jd, delta, dl = out.demand_jacobian, out.pose_correction, out.length_correction_m
    e00, e10, e20, e01, e11 = _euler_entries(out.demand_pose[4], out.demand_pose[5], math.cos,
                                                  math.sin)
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


@njit(**_JIT)
def _twist_correction(legs, ffc, cfg, st, out, sc) -> None:
    """``dv = J(pose_d) nu``, ``nu = k_task_p (V_d - V)``, ``V = J(pose_est)^-1 v`` masked.

    The same gain as on the pose error keeps the leg loop's damping; ``V`` is the twist the
    encoders see (the demanded one where the solve fails).
    """
    twist_d, twist_est = out.demand_twist, sc.twist_estimate
    if st.fk_converged:                   # the last solve converged: J at the estimate
        ok = kernels.solve6_into(st.fk_jacobian, st.legs_velocity_m_s, sc.solve_work, twist_est)
    else:                                 # J at the last estimate, computed here
        j_est = sc.fk_matrices[0]
        kernels.jacobian_lengths_into(st.estimate, legs, _neutral_height(ffc), j_est,
                                   sc.lengths_at_estimate)
        ok = kernels.solve6_into(j_est, st.legs_velocity_m_s, sc.solve_work, twist_est)
    if not ok:
        _copy6(twist_d, twist_est)
    nu, jd, dv = sc.twist_correction, out.demand_jacobian, out.velocity_correction_m_s
    for j in range(6):
        nu[j] = cfg.k_task_p * (twist_d[j] - twist_est[j]) if out.compensated[j] else 0.0
    for i in range(6):
        acc = 0.0
        for k in range(6):
            acc += jd[i, k] * nu[k]
        dv[i] = acc


@njit(**_JIT)
def _compensate(legs, ffc, cfg, st, out, sc) -> None:
    """Coupling compensation: ``delta``, ``dl``, ``dv`` (zero where it does not act)."""
    out.length_correction_m[:] = 0.0
    out.velocity_correction_m_s[:] = 0.0
    out.pose_correction[:] = 0.0
    out.compensated[:] = 0
    if cfg.coupling_compensation and out.legs_fresh and st.estimate_valid:
        _task_correction(cfg, st, out, sc)
        _length_correction(out)
        _twist_correction(legs, ffc, cfg, st, out, sc)
    elif not cfg.coupling_compensation:
        st.task_integral[:] = 0.0


@njit(**_JIT)
def _pid_errors(out) -> int:
    """``ERR_*`` bit of the PID's input check (PID.update's), 0 if the inputs are finite."""
    if not (math.isfinite(out.dt_s) and out.dt_s >= 0.0):
        return ERR_DT
    if not _finite6(out.error_m):
        return ERR_E
    if not _finite6(out.error_rate_m_s):
        return ERR_ED
    if not _finite6(out.feedforward_a):
        return ERR_OFF
    return 0


@njit(**_JIT)
def _feedback(cfg, st, out) -> int:
    """PID of eq 33 on the compensated length and velocity errors; ``ERR_*`` or 0."""
    e, ed = out.error_m, out.error_rate_m_s
    for i in range(6):
        e[i] = out.demanded_length_m[i] + out.length_correction_m[i] - st.legs_length_m[i]
        ed[i] = out.leg_rate_m_s[i] + out.velocity_correction_m_s[i] - st.legs_velocity_m_s[i]
    err = _pid_errors(out)
    if err:
        return err
    for i in range(6):
        p, integral, d, _ = _pid_leg(e[i], ed[i], out.feedforward_a[i], out.dt_s,
                                     st.integral_a[i], cfg.kp_a_per_m, cfg.ki_a_per_m_s,
                                     cfg.kd_a_s_per_m, cfg.integral_limit_a,
                                     cfg.current_limit_a)
        st.integral_a[i] = integral
        out.feedback_a[i] = p + integral + d
    return 0


@njit(**_JIT)
def _pid_and_saturate(cfg, st, out) -> int:
    """Feedback (eq 33) while the legs are fresh, then the saturation (eq 32); ``ERR_*``."""
    ff, fb, limit = out.feedforward_a, out.feedback_a, cfg.current_limit_a
    if out.legs_fresh:
        err = _feedback(cfg, st, out)
        if err:
            return err
    else:
        fb[:] = 0.0
    # stale legs, stale_action zero: no current; feedforward_a still reports c^(f)
    zero = not out.legs_fresh and cfg.stale_action == _STALE_ZERO
    any_sat = False
    for i in range(6):
        raw = 0.0 if zero else ff[i] + fb[i]
        out.total_a[i] = _clip(raw, limit)
        sat = abs(raw) > limit
        out.saturated[i] = 1 if sat else 0
        any_sat = any_sat or sat
    st.last_saturated = any_sat
    if any_sat:
        st.saturation_events += 1
    return 0


@njit(**_JIT)
def _feedback_phase(t_s: float, length, velocity, have_legs: bool, monitor: bool, legs, ffc,
                    cfg, state, output, scratch) -> int:
    """Legs, pose estimate, compensation, PID (eq 33) and saturation (eq 32); event bits."""
    st, out, sc = state[0], output[0], scratch[0]
    _cache_held_feedforward(cfg, st, out)
    ev = _accept_legs(t_s, length, velocity, have_legs, cfg, st, out, sc)
    ev |= _estimate_pose(have_legs, monitor, legs, ffc, cfg, st, out, sc)
    _monitor_condition(monitor, st, out, sc)
    # the feedforward of the demand used (computed in the demand phase)
    ev |= _episode(st.episode_ff, out.feedforward_failed, EV_FF)
    st.episode_ff = out.feedforward_failed
    _update_demanded(cfg, st, out, sc)
    _compensate(legs, ffc, cfg, st, out, sc)
    err = _pid_and_saturate(cfg, st, out)
    if err:
        return ev | err
    for i in range(6):
        out.demanded_velocity_m_s[i] = out.leg_rate_m_s[i] if out.demand_valid else 0.0
    return ev


# -------------------------------------------------------------------------- entry points
# Explicit signatures: compiled (or loaded from numba's cache) at import, and any other
# argument type is a TypeError instead of a compilation of seconds in the middle of a run.
# Inputs: any 1-D float64 array (read-only and strided ones too).
_IN = types.Array(types.float64, 1, 'A', readonly=True)
_RO1 = types.Array(types.float64, 1, 'C', readonly=True)
_RO2 = types.Array(types.float64, 2, 'C', readonly=True)
_CFG = types.Array(numba.from_dtype(CONFIG), 1, 'C', readonly=True)
_ST = types.Array(numba.from_dtype(STATE), 1, 'C')
_OUT = types.Array(numba.from_dtype(OUTPUT), 1, 'C')
_SC = types.Array(numba.from_dtype(SCRATCH), 1, 'C')
_f8, _b1, _i8 = types.float64, types.boolean, types.int64


@njit(_i8(_f8, _IN, _IN, _IN, _IN, _IN, _b1, _b1, _b1, _RO2, _RO1, _CFG, _ST, _OUT, _SC),
      **_JIT)
def _step(t_s, pose, twist, accel, length, velocity, have_demand, have_legs, monitor, legs,
          ffc, cfg, state, output, scratch):
    c = cfg[0]
    ev = _demand_phase(t_s, pose, twist, accel, have_demand, legs, ffc, c, state, output,
                       scratch)
    return ev | _feedback_phase(t_s, length, velocity, have_legs, monitor, legs, ffc, c,
                                state, output, scratch)


@njit(types.void(_ST, _OUT), **_JIT)
def _reset_entry(state, output):
    _reset(state, output)


# Python's calls pass the records as their bytes: numba's dispatcher types a structured array
# argument ~150 ns slower than a plain one (4 records: ~0.5 us of a ~6 us step), and the
# views below cost nothing. Compiled callers (stewart_sim.engines.offline) call the entry points
# above with the records themselves.
_RO_U8 = types.Array(types.uint8, 1, 'C', readonly=True)
_U8 = types.uint8[::1]


@njit(_i8(_f8, _IN, _IN, _IN, _IN, _IN, _b1, _b1, _b1, _RO2, _RO1, _RO_U8, _U8, _U8, _U8),
      **_JIT)
def _step_bytes(t_s, pose, twist, accel, length, velocity, have_demand, have_legs, monitor,
                legs, ffc, cfg, state, output, scratch):
    return _step(t_s, pose, twist, accel, length, velocity, have_demand, have_legs, monitor,
                 legs, ffc, cfg.view(CONFIG), state.view(STATE), output.view(OUTPUT),
                 scratch.view(SCRATCH))


#: One control step: ``step(t_s, pose, twist, accel, length_m, velocity_m_s, have_demand,
#: have_legs, monitor, leg_table, ff_constants, config, state, output, scratch) -> event bits``.
step = _step
reset = _reset_entry
#: The same for Python callers: the records' arguments as :func:`python_arguments` gives them
#: (their bytes; the records themselves where numba is disabled).
python_step = _step if _JIT_DISABLED else _step_bytes


class Kernel(NamedTuple):
    """What the compiled step of one controller works on, by name (a compiled loop's input).

    ``step(t_s, ..., k.legs, k.constants, k.config, k.state, k.output, k.scratch)``; numba
    takes the tuple itself as an argument and reads its fields by name.
    """

    legs: np.ndarray            #: the model's leg table (read-only)
    constants: np.ndarray       #: the packed platform (kernels.pack_platform, read-only)
    config: np.ndarray          #: CONFIG record (read-only)
    state: np.ndarray           #: STATE record
    output: np.ndarray          #: OUTPUT record
    scratch: np.ndarray         #: SCRATCH record


def python_arguments(kernel: Kernel) -> tuple:
    """Return the last arguments of :data:`python_step` for ``kernel``."""
    records: tuple = kernel[2:]
    if not _JIT_DISABLED:
        records = tuple(r.view(np.uint8) for r in records)
    return (kernel.legs, kernel.constants) + records


def derived_config(config: ControllerConfig, platform: Platform) -> dict:
    """Values of :data:`DERIVED_CONFIG` for ``config`` on ``platform``."""
    fk = inspect.signature(forward_kinematics).parameters     # its defaults, as it has them
    offsets = np.asarray(platform.encoder_offsets_m, dtype=float)
    return {'demand_min_length_m': platform.min_length_m + config.demand_stroke_margin_m,
            'demand_max_length_m': platform.max_length_m - config.demand_stroke_margin_m,
            'current_limit_a': float(platform.actuator.current_limit_a),
            'fk_max_step_m': fk['max_step_m'].default,
            'fk_max_step_rad': fk['max_step_rad'].default,
            'encoder_offsets_m': offsets, 'has_encoder_offsets': bool(np.any(offsets != 0.0))}


def pack_config(config: ControllerConfig, platform: Platform) -> np.ndarray:
    """Return the (read-only) :data:`CONFIG` record of ``config`` on ``platform``.

    Every field of ``config`` under its name, a text as the index of its value among its
    ``choices`` metadata; then :func:`derived_config`.
    """
    record = new_record(CONFIG)
    for f in dataclasses.fields(config):
        value: Any = getattr(config, f.name)
        choices = f.metadata.get('choices')
        record[f.name] = choices.index(value) if choices else value
    for name, value in derived_config(config, platform).items():
        record[name] = value
    record.flags.writeable = False
    return record


def new_state():
    """Fresh ``(state, output, scratch)`` records (arrays of one element), reset."""
    state, output, scratch = new_record(STATE), new_record(OUTPUT), new_record(SCRATCH)
    reset(state, output)
    return state, output, scratch


def warm_up() -> float:
    """Load (or compile) the entry points by running each once; returns the seconds."""
    from stewart_model import default_platform
    t0 = time.perf_counter()
    platform = default_platform()
    legs = kernels.leg_table(platform)
    ffc = kernels.pack_platform(platform)
    ffc.flags.writeable = False
    cfg = pack_config(ControllerConfig(), platform)
    z = np.zeros(6)
    state, output, scratch = new_state()
    lengths = platform.neutral_lengths_m.astype(float)
    step(0.0, z, z, z, lengths, z, True, True, True, legs, ffc, cfg, state, output, scratch)
    k = python_arguments(Kernel(legs, ffc, cfg, state, output, scratch))
    python_step(1e-3, z, z, z, lengths, z, True, True, True, *k)
    return time.perf_counter() - t0
