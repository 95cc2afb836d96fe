r"""Plain-numpy reference of the control law (paper eqs 32-33, docs/CONTROLLER.md).

An independent oracle for the compiled step (:mod:`stewart_control._compiled_step`): it is
written from the paper and docs/CONTROLLER.md, not from the compiled source, and it uses only
stewart_model's public, separately tested numpy functions (inverse kinematics, the leg
Jacobian, the Euler-rate matrix, forward kinematics, the feedforward). It is slow (a few
hundred microseconds per step) and allocates freely: it is for tests, not for the 1 kHz loop.

The rules, each in one place:

* **Time** (:meth:`ReferenceController._advance_time`): ``dt_k = t_k - t_{k-1}``,
  ``nominal_dt_s`` on the first step after a reset; a step earlier than the previous one resets
  the controller first (event ``time_back``).
* **Demand** (:func:`check_demand`): accepted when pose, twist and accel are finite, every leg
  of the pose lies in ``[min + margin, max - margin]`` and ``cond(J(pose)) <= limit``;
  otherwise the last accepted pose is held at rest (zero twist and accel), neutral if none yet.
  A missing demand (``pose=None``) holds it too without counting as a rejection (and ends a
  rejection episode).
* **Feedforward** (:func:`feedforward_of`): ``stewart_model.feedforward`` of the demand used;
  a model that raises gives zero force and current for the step.
* **Demanded DOFs** (:func:`update_demanded`): ``j`` is demanded from the first step whose
  demand moved it more than the threshold from its first value (angles wrapped) or whose pose
  rate (translational velocity; Euler-angle rates ``E(rpy)^{-1} omega``) exceeds the threshold
  per second; it stays demanded until a reset. A DOF that becomes demanded has its task
  integral zeroed.
* **Legs** (:meth:`ReferenceController._accept_legs`): a finite reading (after subtracting the
  encoder offsets) replaces the last one; they are fresh while ``t - t_reading <=
  legstate_timeout_s``, stale otherwise (also before the first reading).
* **Estimate** (:meth:`ReferenceController._estimate`): forward kinematics of the fresh lengths
  warm-started from the last estimate; a failed solve keeps the last estimate.
* **Compensation** (:func:`task_pi`, :func:`compensation`): the task-space PI of
  docs/CONTROLLER.md, ``dl = J(pose_d) diag(I, E(rpy_d)) delta``, ``dv = J(pose_d) nu``.
* **PID and saturation** (:func:`pid_step`, :func:`saturate`): eq 33 with conditional
  integration, eq 32.
* **Stale legs**: no feedback; ``feedforward`` commands ``clip(c^(f))``, ``zero`` commands 0 A;
  ``feedforward_a`` reports ``c^(f)`` either way.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Optional, Set, Tuple

import numpy as np
from numpy.typing import NDArray

from stewart_model import (SINGULAR_CONDITION_THRESHOLD, Platform, StewartError,
                           euler_rate_matrix, feedforward, forward_kinematics,
                           jacobian_condition_number, leg_jacobian, leg_lengths,
                           twist_to_pose_rates)
from stewart_model.rotations import wrap_angle

from .controller import ControllerConfig

__all__ = ['ReferenceState', 'ReferenceOutput', 'ReferenceController', 'check_demand',
           'feedforward_of', 'update_demanded', 'pose_error', 'task_pi', 'compensation',
           'pid_step', 'saturate']

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_ANGLES = slice(3, 6)


def _zeros() -> Array:
    return np.zeros(6)


@dataclass
class ReferenceState:
    """Everything the law remembers between steps; :meth:`ReferenceController.reset` clears it.

    Attributes
    ----------
    prev_t_s : float or None
        Time of the previous step [s]; None after a reset.
    held_pose : ndarray (6,)
        Last accepted demand pose [m, rad] (neutral before the first).
    first_pose : ndarray (6,) or None
        First demand pose used since the reset (origin of the "moved" test).
    demanded : ndarray of bool (6,)
        DOFs the demand has moved since the reset.
    integral_a : ndarray (6,)
        PID integral current ``I`` [A].
    task_integral : ndarray (6,)
        Task-space integral ``z`` [m, rad].
    have_legs : bool
        A reading has been accepted since the reset.
    legs_length_m, legs_velocity_m_s : ndarray (6,)
        Last accepted reading (encoder offsets removed) [m, m/s].
    legs_t_s : float
        Its time [s].
    estimate : ndarray (6,)
        Last converged pose estimate [m, rad] (warm start of the next solve).
    estimate_valid : bool
        A solve has converged since the reset.
    estimate_converged : bool
        The last solve converged (kept on steps without a solve).
    saturated_prev : bool
        A leg saturated on the previous step (freezes the task integral).
    episodes : set of str
        Open bad-input episodes (``demand``, ``legs``, ``stale``, ``fk``, ``ff``).
    saturation_events, rejected_demands : int
        Counters since construction (a reset keeps them).
    """

    prev_t_s: Optional[float] = None
    held_pose: Array = field(default_factory=_zeros)
    first_pose: Optional[Array] = None
    demanded: BoolArray = field(default_factory=lambda: np.zeros(6, dtype=bool))
    integral_a: Array = field(default_factory=_zeros)
    task_integral: Array = field(default_factory=_zeros)
    have_legs: bool = False
    legs_length_m: Array = field(default_factory=_zeros)
    legs_velocity_m_s: Array = field(default_factory=_zeros)
    legs_t_s: float = 0.0
    estimate: Array = field(default_factory=_zeros)
    estimate_valid: bool = False
    estimate_converged: bool = False
    saturated_prev: bool = False
    episodes: Set[str] = field(default_factory=set)
    saturation_events: int = 0
    rejected_demands: int = 0


@dataclass
class ReferenceOutput:
    """One step of the reference (the fields of :class:`stewart_control.controller.StepOutput`).

    ``events`` holds names: ``time_back``, ``demand``/``demand_end``, ``legs``/``legs_end``,
    ``stale``/``stale_end``, ``fk``/``fk_end``, ``ff``/``ff_end`` (episode start / end).
    """

    total_a: Array
    feedforward_a: Array
    feedback_a: Array
    saturated: BoolArray
    demanded_length_m: Array
    demanded_velocity_m_s: Array
    demanded_force_n: Array
    length_correction_m: Array
    pose_correction: Array
    compensated_dofs: BoolArray
    demand_pose: Array
    demand_twist: Array
    demand_accel: Array
    estimate_pose: Array
    estimate_converged: bool
    estimate_valid: bool
    pid_integral_a: Array
    demand_valid: bool
    legs_fresh: bool
    saturation_events: int
    rejected_demands: int
    events: Tuple[str, ...]


# ---------------------------------------------------------------------------- the rules
def check_demand(platform: Platform, config: ControllerConfig, pose: Array, twist: Array,
                 accel: Array) -> bool:
    """Return whether a demand is accepted (docs/CONTROLLER.md "Bad input").

    Finite pose, twist and accel; every leg in ``[min + margin, max - margin]``; the
    leg-Jacobian 2-norm condition number at most ``demand_condition_limit``.
    """
    if not (np.isfinite(pose).all() and np.isfinite(twist).all() and np.isfinite(accel).all()):
        return False
    margin = config.demand_stroke_margin_m
    lengths = leg_lengths(platform, pose)
    if ((lengths < platform.min_length_m + margin) | (lengths > platform.max_length_m - margin)
            ).any():
        return False
    return bool(jacobian_condition_number(platform, pose) <= config.demand_condition_limit)


def feedforward_of(platform: Platform, model: str, pose: Array, twist: Array, accel: Array
                   ) -> Tuple[Array, Array, Array, Array, bool]:
    """Return ``l_d, v_d, F_d, c^(f)`` of a demand and whether the model worked.

    Steps 1-3 of docs/CONTROLLER.md "Feedforward"; a model that raises gives zero force and
    current (the lengths and rates then come from the kinematics alone).
    """
    try:
        ff = feedforward(platform, pose, twist, accel, model, condition=False)
    except StewartError:
        lengths = leg_lengths(platform, pose)
        return lengths, leg_jacobian(platform, pose) @ twist, _zeros(), _zeros(), False
    return (np.asarray(ff.lengths_m), np.asarray(ff.length_rates_m_s),
            np.asarray(ff.axial_force_n), np.asarray(ff.current_a), True)


def _thresholds(config: ControllerConfig) -> Array:
    return np.array([config.demanded_threshold_m] * 3 + [config.demanded_threshold_rad] * 3)


def update_demanded(config: ControllerConfig, state: ReferenceState, pose: Array,
                    twist: Array) -> None:
    """Mark the DOFs this demand moves (docs/CONTROLLER.md "Which DOFs"), zero their ``z``.

    Moved: ``|pose - first|`` (angles wrapped) above the threshold; fast: the pose rate
    ``(v_p, E(rpy)^{-1} omega)`` above the threshold per second.
    """
    if state.first_pose is None:
        state.first_pose = pose.copy()
    moved = pose - state.first_pose
    moved[_ANGLES] = wrap_angle(moved[_ANGLES])
    rates = twist_to_pose_rates(pose, twist)
    thr = _thresholds(config)
    newly = ((np.abs(moved) > thr) | (np.abs(rates) > thr)) & ~state.demanded
    state.demanded |= newly
    state.task_integral[newly] = 0.0


def pose_error(pose_d: Array, pose_est: Array) -> Array:
    """Return ``pose_d - pose_est`` with the angle differences wrapped to ``[-pi, pi)``."""
    e = pose_d - pose_est
    e[_ANGLES] = wrap_angle(e[_ANGLES])
    return e


def _limits(config: ControllerConfig) -> Array:
    return np.array([config.task_correction_limit_m] * 3 + [config.task_correction_limit_rad] * 3)


def task_pi(config: ControllerConfig, z: Array, e_masked: Array, dt_s: float, frozen: bool
            ) -> Tuple[Array, Array]:
    """Return the new task integral ``z_k`` and the pose correction ``delta``.

    ``z_k = clip(z_{k-1} + k_task_i e dt, +-limits)`` (``z_{k-1}`` while frozen),
    ``delta = clip(k_task_p e + z_k, +-limits)``, ``e`` already masked.
    """
    lim = _limits(config)
    z_new = z if frozen else np.clip(z + config.k_task_i_per_s * e_masked * dt_s, -lim, lim)
    delta = np.clip(config.k_task_p * e_masked + z_new, -lim, lim)
    return z_new, delta


def compensation(platform: Platform, config: ControllerConfig, pose_d: Array, twist_d: Array,
                 pose_est: Array, velocity_m_s: Array, mask: BoolArray, delta: Array
                 ) -> Tuple[Array, Array]:
    """Return ``dl = J(pose_d) diag(I, E(rpy_d)) delta`` and ``dv = J(pose_d) nu``.

    ``nu = k_task_p S (V_d - J(pose_est)^{-1} v)``; ``nu = 0`` when ``J(pose_est)`` is
    singular.
    """
    J_d = leg_jacobian(platform, pose_d)
    T = np.eye(6)
    T[3:, 3:] = euler_rate_matrix(pose_d[_ANGLES])
    dl = J_d @ (T @ delta)
    try:
        v_est = np.linalg.solve(leg_jacobian(platform, pose_est), velocity_m_s)
    except np.linalg.LinAlgError:
        return dl, _zeros()
    nu = config.k_task_p * np.where(mask, twist_d - v_est, 0.0)
    return dl, J_d @ nu


def pid_step(config: ControllerConfig, e_m: Array, e_rate_m_s: Array, offset_a: Array,
             dt_s: float, integral_a: Array, limit_a: float) -> Tuple[Array, Array]:
    """Return ``c^(b)`` and ``I_k`` of eq 33 with conditional integration (all legs).

    ``I_k = I_{k-1}`` where ``|c^(f) + k_p e + I~ + k_D e'| > c_max`` and ``sgn delta =
    sgn u~``; else ``I~ = clip(I_{k-1} + k_i e dt, +-I_max)``.
    """
    p = config.kp_a_per_m * e_m
    d = config.kd_a_s_per_m * e_rate_m_s
    delta = config.ki_a_per_m_s * e_m * dt_s
    trial = np.clip(integral_a + delta, -config.integral_limit_a, config.integral_limit_a)
    u_trial = offset_a + p + trial + d
    winding = (np.abs(u_trial) > limit_a) & (np.sign(delta) == np.sign(u_trial)) & (delta != 0)
    integral = np.where(winding, integral_a, trial)
    return p + integral + d, integral


def saturate(command_a: Array, limit_a: float) -> Tuple[Array, BoolArray]:
    """Eq 32: ``clip(c, +-c_max)`` and where it clipped."""
    return np.clip(command_a, -limit_a, limit_a), np.abs(command_a) > limit_a


# ---------------------------------------------------------------------------- the controller
@dataclass
class _Step:
    """What one step has computed so far (internal)."""

    t_s: float
    dt_s: float
    events: list
    pose: Array = field(default_factory=_zeros)
    twist: Array = field(default_factory=_zeros)
    accel: Array = field(default_factory=_zeros)
    demand_valid: bool = False
    fresh: bool = False
    fk_failed: bool = False


class ReferenceController:
    """The law of docs/CONTROLLER.md, step by step in numpy (module docstring for the rules).

    Parameters
    ----------
    platform : Platform
    config : ControllerConfig
    """

    def __init__(self, platform: Platform, config: ControllerConfig) -> None:
        self.platform = platform
        self.config = config
        self.limit_a = float(platform.actuator.current_limit_a)
        self.offsets_m = np.asarray(platform.encoder_offsets_m, dtype=float)
        self.state = ReferenceState()

    def reconfigure(self, **changes: Any) -> None:
        """Change settings; switching compensation off zeroes the task integral."""
        old = self.config
        self.config = dataclasses.replace(old, **changes)
        if old.coupling_compensation and not self.config.coupling_compensation:
            self.state.task_integral = _zeros()

    def reset(self) -> None:
        """Forget everything but the counters."""
        s = self.state
        self.state = ReferenceState(saturation_events=s.saturation_events,
                                    rejected_demands=s.rejected_demands)

    def _episode(self, step: _Step, name: str, active: bool) -> None:
        """Report an episode once at its start (``name``) and once at its end."""
        if active and name not in self.state.episodes:
            self.state.episodes.add(name)
            step.events.append(name)
        elif not active and name in self.state.episodes:
            self.state.episodes.discard(name)
            step.events.append(name + '_end')

    def _advance_time(self, t_s: float) -> _Step:
        events: list = []
        if self.state.prev_t_s is not None and t_s < self.state.prev_t_s:
            self.reset()
            events.append('time_back')
        prev = self.state.prev_t_s
        dt_s = self.config.nominal_dt_s if prev is None else t_s - prev
        self.state.prev_t_s = t_s
        return _Step(t_s=t_s, dt_s=dt_s, events=events)

    def _use_demand(self, step: _Step, pose: Optional[Array], twist: Array,
                    accel: Array) -> None:
        s = self.state
        # A rejection episode is a run of rejected demands: a step without one ends it too.
        ok = pose is None or check_demand(self.platform, self.config, pose, twist, accel)
        self._episode(step, 'demand', not ok)
        if pose is not None:
            if ok:
                step.pose, step.twist, step.accel = pose.copy(), twist.copy(), accel.copy()
                s.held_pose = pose.copy()
                step.demand_valid = True
                return
            s.rejected_demands += 1
        step.pose = s.held_pose.copy()

    def _accept_legs(self, step: _Step, length_m: Optional[Array],
                     velocity_m_s: Optional[Array]) -> None:
        s = self.state
        if length_m is not None:
            # lengths without velocities are malformed (step_arrays reads them as NaN)
            velocity = np.full(6, np.nan) if velocity_m_s is None else velocity_m_s
            ok = bool(np.isfinite(length_m).all() and np.isfinite(velocity).all())
            self._episode(step, 'legs', not ok)
            if ok:
                s.legs_length_m = length_m - self.offsets_m
                s.legs_velocity_m_s = velocity.copy()
                s.legs_t_s = step.t_s
                s.have_legs = True
        step.fresh = (s.have_legs
                      and step.t_s - s.legs_t_s <= self.config.legstate_timeout_s)
        # No reading yet counts as stale from the first step (docs/CONTROLLER.md "Bad input").
        self._episode(step, 'stale', not step.fresh)

    def _estimate(self, step: _Step) -> None:
        s, c = self.state, self.config
        if not step.fresh:
            return
        fk = forward_kinematics(self.platform, s.legs_length_m, initial_pose=s.estimate,
                                tol_m=c.fk_tolerance_m, max_iterations=c.fk_max_iterations,
                                raise_on_failure=False, check_stroke=False)
        ok = bool(fk.converged) and float(fk.jacobian_condition) <= SINGULAR_CONDITION_THRESHOLD
        step.fk_failed, s.estimate_converged = not ok, ok
        self._episode(step, 'fk', not ok)
        if ok:
            s.estimate = np.asarray(fk.pose, dtype=float).copy()
            s.estimate_valid = True

    def _compensate(self, step: _Step) -> Tuple[Array, Array, Array, BoolArray]:
        """Return ``dl, dv, delta`` and the compensated mask of this step."""
        s, c = self.state, self.config
        mask = np.ones(6, dtype=bool) if c.compensation_dofs == 'all' else ~s.demanded
        if not (c.coupling_compensation and step.fresh and s.estimate_valid):
            return _zeros(), _zeros(), _zeros(), np.zeros(6, dtype=bool)
        e = np.where(mask, pose_error(step.pose, s.estimate), 0.0)
        frozen = s.saturated_prev or step.fk_failed
        s.task_integral, delta = task_pi(c, s.task_integral, e, step.dt_s, frozen)
        dl, dv = compensation(self.platform, c, step.pose, step.twist, s.estimate,
                              s.legs_velocity_m_s, mask, delta)
        return dl, dv, delta, mask

    def step(self, t_s: float, pose: Optional[Array], twist: Optional[Array] = None,
             accel: Optional[Array] = None, length_m: Optional[Array] = None,
             velocity_m_s: Optional[Array] = None) -> ReferenceOutput:
        """One control step (the arguments of ``Controller.step_arrays``)."""
        s, c = self.state, self.config
        step = self._advance_time(float(t_s))
        s = self.state
        self._use_demand(step, pose, _zeros() if twist is None else twist,
                         _zeros() if accel is None else accel)
        l_d, v_d, f_d, c_f, ff_ok = feedforward_of(self.platform, c.feedforward_model,
                                                   step.pose, step.twist, step.accel)
        self._episode(step, 'ff', not ff_ok)
        update_demanded(c, s, step.pose, step.twist)
        self._accept_legs(step, length_m, velocity_m_s)
        self._estimate(step)
        dl, dv, delta, mask = self._compensate(step)
        if step.fresh:
            c_b, s.integral_a = pid_step(c, l_d + dl - s.legs_length_m,
                                         v_d + dv - s.legs_velocity_m_s, c_f, step.dt_s,
                                         s.integral_a, self.limit_a)
            total, sat = saturate(c_f + c_b, self.limit_a)
        else:
            c_b = _zeros()
            total, sat = saturate(c_f, self.limit_a)
            if c.stale_action == 'zero':
                total, sat = _zeros(), np.zeros(6, dtype=bool)
        s.saturated_prev = bool(sat.any())
        s.saturation_events += int(sat.any())
        return ReferenceOutput(
            total_a=total, feedforward_a=c_f, feedback_a=c_b, saturated=sat,
            demanded_length_m=l_d, demanded_velocity_m_s=v_d, demanded_force_n=f_d,
            length_correction_m=dl, pose_correction=delta, compensated_dofs=mask,
            demand_pose=step.pose, demand_twist=step.twist, demand_accel=step.accel,
            estimate_pose=s.estimate.copy(), estimate_converged=s.estimate_converged,
            estimate_valid=s.estimate_valid, pid_integral_a=s.integral_a.copy(),
            demand_valid=step.demand_valid, legs_fresh=step.fresh,
            saturation_events=s.saturation_events, rejected_demands=s.rejected_demands,
            events=tuple(step.events))
