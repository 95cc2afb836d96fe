"""Feedforward-feedback controller of the six leg currents (paper section 4), without ROS.

One :class:`Controller` per platform; call :meth:`Controller.step` once per control step with
the demanded motion and the measured legs, and get a :class:`Command`:

.. math::

    c_i = \\operatorname{clip}(c_i^{(f)} + c_i^{(b)}, \\pm c_{max}) \\qquad \\text{(eq 32)}

* ``c^(f)``: inverse kinematics of the demand (eqs 15-24), inverse dynamics of the selected
  model (``none`` = zero, ``rigid``, ``enhanced`` = the paper's eqs 25-31, ``exact``) and the
  ball-screw actuator (eqs 34-37, :func:`stewart_model.actuator.motor_current`).
* ``c^(b)``: per-leg PID on the length error, derivative on the velocity error (eq 33), see
  :mod:`stewart_control.pid` for the discrete law and the anti-windup.
* Coupling compensation (switchable, the paper's conclusion): the platform pose is estimated by
  forward kinematics from the measured lengths; its error in the *undemanded* degrees of freedom
  goes through a task-space PI whose output, a small pose correction ``delta``, is mapped to a
  leg-length correction ``dl = J_pose(pose_d) delta`` added to the demanded lengths the PID
  tracks. docs/CONTROLLER.md explains it.

Bad input never reaches the motors: a non-finite demand, one outside the strokes or one too
close to a singularity is replaced by the last valid pose at rest; missing or non-finite leg
measurements for longer than ``legstate_timeout_s`` suspend the feedback. Each such episode is
reported once through :attr:`Command.events`.

Example (plant and controller offline, one process)::

    ctrl = Controller(platform, ControllerConfig.from_params(platform.params))
    cmd = ctrl.step(t_s, Demand(pose, twist, accel), LegMeasurement(l, v, f))
    plant.apply(cmd.total_a)
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from stewart_model import _compiled
from stewart_model.errors import ParameterError, StewartError
from stewart_model.feedforward import Feedforward, feedforward
from stewart_model.forward_kinematics import forward_kinematics
from stewart_model.geometry import Platform
from stewart_model.kinematics import leg_jacobian
from stewart_model.params import PlatformParams
from stewart_model.rotations import euler_rate_matrix

from .pid import PID, PIDGains

__all__ = [
    'FEEDFORWARD_MODELS', 'COMPENSATION_DOFS', 'STALE_ACTIONS',
    'ControllerConfig', 'validate_config', 'Demand', 'LegMeasurement', 'PoseEstimateResult',
    'Command', 'Controller',
]

Array = NDArray[np.float64]

#: Valid feedforward models; ``none`` gives zero feedforward current.
FEEDFORWARD_MODELS: Tuple[str, ...] = ('none', 'rigid', 'enhanced', 'exact')
#: Which pose-error components the coupling compensation acts on.
COMPENSATION_DOFS: Tuple[str, ...] = ('undemanded', 'all')
#: What the controller commands while the leg measurements are stale.
STALE_ACTIONS: Tuple[str, ...] = ('feedforward', 'zero')

_DOF_NAMES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller core can be told; SI units, unit in the name.

    Attributes
    ----------
    feedforward_model : str
        One of :data:`FEEDFORWARD_MODELS`.
    kp_a_per_m, ki_a_per_m_s, kd_a_s_per_m : float
        PID gains of eq 33 [A/m, A/(m s), A s/m], >= 0.
    integral_limit_a : float
        Bound on the PID integral current [A], > 0.
    coupling_compensation : bool
        Enable the task-space coupling compensation.
    compensation_dofs : str
        ``undemanded``: act only on the DOFs the demand has not moved beyond the thresholds
        since the last reset; ``all``: act on all six.
    demanded_threshold_m, demanded_threshold_rad : float
        A DOF counts as demanded (for the rest of the run) once the demand has moved it this
        far from its first value [m, rad], or demands a rate above this value per second
        [m/s, rad/s]; > 0.
    k_task_p : float
        Task-space proportional gain [-] (pose correction per pose error), >= 0.
    k_task_i_per_s : float
        Task-space integral gain [1/s], >= 0.
    task_correction_limit_m, task_correction_limit_rad : float
        Bound on each component of the pose correction ``delta`` [m, rad], > 0.
    legstate_timeout_s : float
        Leg measurements older than this suspend the feedback [s], > 0.
    stale_action : str
        While stale: ``feedforward`` (feedforward only) or ``zero`` (zero current).
    nominal_dt_s : float
        Step used for the first update after a reset [s], > 0.
    demand_stroke_margin_m : float
        A demand whose legs come closer than this to a stroke end is rejected [m], >= 0.
    demand_condition_limit : float
        A demand whose leg-Jacobian condition number exceeds this is rejected [-], > 1.
    fk_tolerance_m : float
        Forward-kinematics tolerance on the leg lengths [m], > 0.
    fk_max_iterations : int
        Forward-kinematics Newton iterations per step, >= 1.
    """

    feedforward_model: str = 'enhanced'
    kp_a_per_m: float = 870.0
    ki_a_per_m_s: float = 2700.0
    kd_a_s_per_m: float = 44.0
    integral_limit_a: float = 10.0
    coupling_compensation: bool = False
    compensation_dofs: str = 'undemanded'
    demanded_threshold_m: float = 1.0e-3
    demanded_threshold_rad: float = 1.0e-3
    k_task_p: float = 4.0
    k_task_i_per_s: float = 20.0
    task_correction_limit_m: float = 0.02
    task_correction_limit_rad: float = 0.02
    legstate_timeout_s: float = 0.1
    stale_action: str = 'feedforward'
    nominal_dt_s: float = 1.0e-3
    demand_stroke_margin_m: float = 0.0
    demand_condition_limit: float = 100.0
    fk_tolerance_m: float = 1.0e-10
    fk_max_iterations: int = 30

    @classmethod
    def from_params(cls, params: PlatformParams, **overrides: Any) -> 'ControllerConfig':
        """Defaults with the gains and rate of the platform file's ``control`` group.

        Parameters
        ----------
        params : PlatformParams
        **overrides
            Any field of :class:`ControllerConfig`.

        Raises
        ------
        ParameterError
            Unknown field or invalid value (:func:`validate_config`).
        """
        c = params.control
        base = dict(kp_a_per_m=c.kp_a_per_m, ki_a_per_m_s=c.ki_a_per_m_s,
                    kd_a_s_per_m=c.kd_a_s_per_m, nominal_dt_s=1.0 / c.rate_hz)
        base.update(overrides)
        return validate_config(_make_config(base))

    def replace(self, **changes: Any) -> 'ControllerConfig':
        """A validated copy with some fields changed (unknown names raise ParameterError)."""
        return validate_config(_make_config({**dataclasses.asdict(self), **changes}))


def _make_config(values: dict) -> ControllerConfig:
    names = {f.name for f in dataclasses.fields(ControllerConfig)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ParameterError(f'{unknown[0]}: unknown controller setting; valid settings are '
                             f'{sorted(names)}.')
    return ControllerConfig(**values)


def _choice(name: str, value: Any, valid: Tuple[str, ...]) -> None:
    if value not in valid:
        raise ParameterError(f'{name}: {value!r} is not valid; valid values are '
                             f'{", ".join(repr(v) for v in valid)}.')


def _number(name: str, value: Any, low: float, strict: bool) -> None:
    ok = (not isinstance(value, bool) and isinstance(value, (int, float))
          and math.isfinite(value) and (value > low if strict else value >= low))
    if not ok:
        rel = '>' if strict else '>='
        raise ParameterError(f'{name}: must be a finite number {rel} {low:g}, got {value!r}.')


def validate_config(config: ControllerConfig) -> ControllerConfig:
    """Check every field; return ``config`` unchanged.

    Raises
    ------
    ParameterError
        Names the field, the bad value and the valid range or choices.
    """
    _choice('feedforward_model', config.feedforward_model, FEEDFORWARD_MODELS)
    _choice('compensation_dofs', config.compensation_dofs, COMPENSATION_DOFS)
    _choice('stale_action', config.stale_action, STALE_ACTIONS)
    if not isinstance(config.coupling_compensation, bool):
        raise ParameterError(f'coupling_compensation: must be a bool, got '
                             f'{config.coupling_compensation!r}.')
    for name in ('kp_a_per_m', 'ki_a_per_m_s', 'kd_a_s_per_m', 'k_task_p', 'k_task_i_per_s',
                 'demand_stroke_margin_m'):
        _number(name, getattr(config, name), 0.0, strict=False)
    for name in ('integral_limit_a', 'demanded_threshold_m', 'demanded_threshold_rad',
                 'task_correction_limit_m', 'task_correction_limit_rad', 'legstate_timeout_s',
                 'nominal_dt_s', 'fk_tolerance_m'):
        _number(name, getattr(config, name), 0.0, strict=True)
    _number('demand_condition_limit', config.demand_condition_limit, 1.0, strict=True)
    it = config.fk_max_iterations
    if isinstance(it, bool) or not isinstance(it, int) or it < 1:
        raise ParameterError(f'fk_max_iterations: must be an integer >= 1, got {it!r}.')
    return config


@dataclass(frozen=True, eq=False)
class Demand:
    """Demanded platform motion (model conventions, world frame).

    Attributes
    ----------
    pose : array_like (6,)
        ``(x, y, z_heave, roll, pitch, yaw)`` [m, rad].
    twist : array_like (6,)
        ``(v_p, omega)`` [m/s, rad/s].
    accel : array_like (6,)
        ``(a_p, omega_dot)`` [m/s^2, rad/s^2].
    """

    pose: Any
    twist: Any = field(default_factory=lambda: np.zeros(6))
    accel: Any = field(default_factory=lambda: np.zeros(6))


@dataclass(frozen=True, eq=False)
class LegMeasurement:
    """Measured legs (LegState).

    Attributes
    ----------
    length_m, velocity_m_s, force_n : array_like (6,)
        Actuated lengths [m], their rates [m/s], axial forces [N] (not used by the law).
    """

    length_m: Any
    velocity_m_s: Any
    force_n: Any = field(default_factory=lambda: np.zeros(6))


@dataclass(frozen=True, eq=False)
class PoseEstimateResult:
    """Forward-kinematics estimate of the platform pose from the measured lengths.

    Attributes
    ----------
    pose : ndarray (6,)
        Estimate [m, rad]; the last converged one when this step's solve failed.
    converged : bool
        This step's solve met its tolerance.
    iterations : int
        Newton iterations this step.
    residual_m : float
        Largest leg-length residual [m].
    jacobian_condition : float
        Leg-Jacobian condition number at the estimate [-].
    valid : bool
        False until a first estimate has converged.
    """

    pose: Array
    converged: bool
    iterations: int
    residual_m: float
    jacobian_condition: float
    valid: bool


@dataclass(frozen=True, eq=False)
class Command:
    """Output of one control step.

    Attributes
    ----------
    t_s : float
        Time of the step [s].
    total_a : ndarray (6,)
        Commanded current ``c_i`` after saturation [A].
    feedforward_a, feedback_a : ndarray (6,)
        ``c^(f)`` and ``c^(b)`` before saturation [A].
    saturated : ndarray of bool (6,)
        Where ``c^(f) + c^(b)`` was clipped at the current limit.
    demanded_length_m, demanded_velocity_m_s : ndarray (6,)
        Inverse kinematics of the demand actually used [m, m/s] (without the compensation).
    demanded_force_n : ndarray (6,)
        Axial forces of the feedforward model [N] (zeros for ``none``).
    length_correction_m : ndarray (6,)
        Coupling-compensation correction added to the lengths the PID tracks [m].
    pose_correction : ndarray (6,)
        Task-space correction ``delta`` [m, rad] behind it.
    compensated_dofs : ndarray of bool (6,)
        DOFs the compensation acted on this step.
    feedforward_model : str
    coupling_compensation : bool
    demand : Demand
        The demand actually used (the held one when the input was rejected).
    demand_valid : bool
        The demand of this step was accepted.
    legs_fresh : bool
        Feedback was computed from a current measurement.
    pose_estimate : PoseEstimateResult
    pid_integral_a : ndarray (6,)
        PID integral current [A].
    saturation_events, rejected_demands : int
        Counters since construction.
    events : tuple of str
        Episode starts/ends of this step (bad input, stale legs, ...), each reported once.
    """

    t_s: float
    total_a: Array
    feedforward_a: Array
    feedback_a: Array
    saturated: NDArray[np.bool_]
    demanded_length_m: Array
    demanded_velocity_m_s: Array
    demanded_force_n: Array
    length_correction_m: Array
    pose_correction: Array
    compensated_dofs: NDArray[np.bool_]
    feedforward_model: str
    coupling_compensation: bool
    demand: Demand
    demand_valid: bool
    legs_fresh: bool
    pose_estimate: PoseEstimateResult
    pid_integral_a: Array
    saturation_events: int
    rejected_demands: int
    events: Tuple[str, ...]


def _wrap(angle: Array) -> Array:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _vec6(x: Any) -> Optional[Array]:
    """(6,) float array, or None if the shape is wrong or a value is not finite."""
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    # A finite sum implies finite entries (NaN and inf propagate): one reduction per call on
    # the 1 kHz path, the exact check only when the sum is not finite.
    if a.shape != (6,) or (not math.isfinite(a.sum()) and not np.isfinite(a).all()):
        return None
    return a


class Controller:
    """Controller core: feedforward + PID feedback + coupling compensation + saturation.

    Parameters
    ----------
    platform : Platform
        The model the feedforward and the kinematics use.
    config : ControllerConfig, optional
        Default: :meth:`ControllerConfig.from_params` of ``platform.params``.

    Notes
    -----
    State: PID integral, task-space integral, last valid demand, last measurement and its time,
    forward-kinematics warm start, the demanded-DOF mask, episode flags. :meth:`reset` clears it.
    The core is deterministic: the same sequence of calls gives bit-identical commands.
    """

    def __init__(self, platform: Platform, config: Optional[ControllerConfig] = None) -> None:
        # Load the compiled FK and feedforward now, not on the first steps of a run.
        _compiled.ensure_loaded(platform)
        self._platform = platform
        self._config = validate_config(config if config is not None
                                       else ControllerConfig.from_params(platform.params))
        self._limit_a = float(platform.actuator.current_limit_a)
        self._pid = PID(self._gains(self._config))
        self.saturation_events = 0
        self.rejected_demands = 0
        self.reset()

    # ------------------------------------------------------------------ configuration
    @staticmethod
    def _gains(c: ControllerConfig) -> PIDGains:
        return PIDGains(c.kp_a_per_m, c.ki_a_per_m_s, c.kd_a_s_per_m, c.integral_limit_a)

    @property
    def config(self) -> ControllerConfig:
        """Current configuration."""
        return self._config

    @property
    def platform(self) -> Platform:
        """The platform model."""
        return self._platform

    @property
    def current_limit_a(self) -> float:
        """Symmetric motor current limit [A] (``actuator.current_limit_a``)."""
        return self._limit_a

    def reconfigure(self, config: Optional[ControllerConfig] = None,
                    **changes: Any) -> ControllerConfig:
        """Switch model, gains, compensation, ... at run time (validated first).

        Parameters
        ----------
        config : ControllerConfig, optional
            New configuration; default the current one.
        **changes
            Fields to change on top of ``config``.

        Returns
        -------
        ControllerConfig
            The configuration now in force.

        Raises
        ------
        ParameterError
            Invalid value; nothing is changed.
        """
        new = validate_config(config if config is not None else self._config)
        if changes:
            new = new.replace(**changes)
        old = self._config
        self._config = new
        self._pid.set_gains(self._gains(new))
        if old.coupling_compensation and not new.coupling_compensation:
            self._task_integral[:] = 0.0
        return new

    def set_feedforward_model(self, model: str) -> None:
        """Select the feedforward model (one of :data:`FEEDFORWARD_MODELS`)."""
        self.reconfigure(feedforward_model=model)

    def reset(self) -> None:
        """Forget all state (integrals, held demand, measurements, estimate, episodes)."""
        self._pid.reset()
        self._task_integral = np.zeros(6)
        self._last_t: Optional[float] = None
        self._held_pose: Optional[Array] = None
        self._held_ff: Optional[Feedforward] = None
        self._ref_pose: Optional[Array] = None
        self._demanded_mask = np.zeros(6, dtype=bool)
        self._legs: Optional[Tuple[Array, Array, Array]] = None
        self._legs_t: Optional[float] = None
        self._estimate = np.zeros(6)
        self._estimate_valid = False
        self._last_fk = PoseEstimateResult(np.zeros(6), False, 0, math.nan, math.nan, False)
        self._episodes: dict = {}
        self._last_saturated = np.zeros(6, dtype=bool)

    # ------------------------------------------------------------------ helpers
    def _episode(self, key: str, active: bool, start: str, end: str, events: list) -> None:
        """Report a condition once when it starts and once when it ends."""
        was = self._episodes.get(key, False)
        if active and not was:
            events.append(start)
        elif was and not active:
            events.append(end)
        self._episodes[key] = active

    def _check_demand(self, demand: Demand
                      ) -> Tuple[Optional[Tuple[Array, Array, Array, Feedforward, str]], str]:
        """``(pose, twist, accel, feedforward, model failure)`` of a valid demand, or
        ``(None, reason)`` when it must not be passed on."""
        pose, twist, accel = _vec6(demand.pose), _vec6(demand.twist), _vec6(demand.accel)
        if pose is None or twist is None or accel is None:
            return None, (f'non-finite or malformed demand (pose {demand.pose!r}, twist '
                          f'{demand.twist!r}, accel {demand.accel!r})')
        p = self._platform
        ff, ff_reason = self._feedforward(pose, twist, accel)
        margin = self._config.demand_stroke_margin_m
        lo, hi = p.min_length_m + margin, p.max_length_m - margin
        lengths = ff.lengths_m
        bad = (lengths < lo) | (lengths > hi)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            return None, (f'unreachable demand: leg {j + 1} length {lengths[j]:.4f} m outside '
                          f'[{lo:.4f}, {hi:.4f}] m at pose {pose.tolist()}')
        cond = ff.jacobian_condition
        if not cond <= self._config.demand_condition_limit:
            return None, (f'demand too close to a singularity: Jacobian condition {cond:.3g} '
                          f'> {self._config.demand_condition_limit:.3g} at pose {pose.tolist()}')
        return (pose, twist, accel, ff, ff_reason), ''

    def _feedforward(self, pose: Array, twist: Array, accel: Array) -> Tuple[Feedforward, str]:
        """Leg kinematics and the model's feedforward (eqs 34-37); if the model fails, its
        kinematics with zero force and current, and the reason."""
        try:
            return feedforward(self._platform, pose, twist, accel,
                               self._config.feedforward_model), ''
        except StewartError as err:
            return feedforward(self._platform, pose, twist, accel, 'none'), str(err)

    def _held(self) -> Tuple[Feedforward, str]:
        """Feedforward of the last valid pose at rest (neutral if there was none)."""
        if self._held_pose is None:
            self._held_pose = np.zeros(6)
        if self._held_ff is None or self._held_ff.model != self._config.feedforward_model:
            ff, reason = self._feedforward(self._held_pose, np.zeros(6), np.zeros(6))
            if reason:
                return ff, reason
            self._held_ff = ff
        return self._held_ff, ''

    def _forward_kinematics(self, lengths: Array) -> PoseEstimateResult:
        c = self._config
        res = forward_kinematics(self._platform, lengths, initial_pose=self._estimate,
                                 tol_m=c.fk_tolerance_m, max_iterations=c.fk_max_iterations,
                                 raise_on_failure=False, check_stroke=False)
        ok = bool(res.converged)
        if ok:
            self._estimate = np.asarray(res.pose, dtype=float).copy()
            self._estimate_valid = True
        return PoseEstimateResult(pose=self._estimate.copy(), converged=ok,
                                  iterations=int(res.iterations),
                                  residual_m=float(res.residual_m),
                                  jacobian_condition=float(res.jacobian_condition),
                                  valid=self._estimate_valid)

    # ------------------------------------------------------------------ the step
    def step(self, t_s: float, demand: Optional[Demand],
             legs: Optional[LegMeasurement]) -> Command:
        """Compute the command of one control step.

        Parameters
        ----------
        t_s : float
            Time of the step [s] (the LegState stamp in lockstep). The PID step is
            ``t_s - t_previous`` (:attr:`ControllerConfig.nominal_dt_s` after a reset). Time
            going backwards resets the controller first.
        demand : Demand or None
            Demanded motion; None holds the last valid one at rest (neutral if none ever).
        legs : LegMeasurement or None
            Measurement of this step; None when there is none (feedback continues on the last
            one until it is older than ``legstate_timeout_s``, then stops).

        Returns
        -------
        Command
        """
        events: list = []
        if self._last_t is not None and t_s < self._last_t:
            events.append(f'time went back from {self._last_t:.6f} s to {t_s:.6f} s: '
                          'controller reset')
            self.reset()
        c = self._config
        dt_s = c.nominal_dt_s if self._last_t is None else t_s - self._last_t
        self._last_t = t_s
        p = self._platform

        # ---- demand: validate, else hold the last valid pose at rest
        if demand is None:
            checked, reason = None, ''
        else:
            checked, reason = self._check_demand(demand)
        demand_valid = checked is not None
        if demand is not None and not demand_valid:
            self.rejected_demands += 1
        self._episode('demand', demand is not None and not demand_valid,
                      f'{reason}; holding the last valid demand at rest',
                      'valid demands again', events)
        if checked is not None:
            pose_d, twist_d, accel_d, ff_d, ff_reason = checked
            self._held_pose, self._held_ff = pose_d.copy(), None
            used = Demand(pose_d.copy(), twist_d.copy(), accel_d.copy())
        else:
            ff_d, ff_reason = self._held()
            pose_d = self._held_pose.copy()
            used = Demand(pose_d, np.zeros(6), np.zeros(6))
        if self._ref_pose is None:
            self._ref_pose = pose_d.copy()

        # ---- legs: accept a finite measurement; otherwise keep the last while fresh
        if legs is not None:
            meas = (_vec6(legs.length_m), _vec6(legs.velocity_m_s), _vec6(legs.force_n))
            legs_ok = meas[0] is not None and meas[1] is not None
            self._episode('legs_invalid', not legs_ok,
                          'non-finite or malformed leg measurement ignored',
                          'leg measurements valid again', events)
            if legs_ok:
                self._legs = (meas[0], meas[1], meas[2] if meas[2] is not None
                              else np.zeros(6))
                self._legs_t = t_s
        fresh = (self._legs_t is not None and t_s - self._legs_t <= c.legstate_timeout_s)
        action = ('feedforward only' if c.stale_action == 'feedforward' else 'zero current')
        self._episode('stale', not fresh,
                      f'no valid leg measurement for more than {c.legstate_timeout_s:g} s: '
                      f'feedback stopped, {action}',
                      'leg measurements fresh again: feedback resumed', events)

        # ---- forward kinematics of the measured lengths (published; used by compensation)
        if self._legs is not None and legs is not None and fresh:
            fk = self._forward_kinematics(self._legs[0])
            self._episode('fk', not fk.converged,
                          f'forward kinematics did not converge (residual {fk.residual_m:.3g} m,'
                          f' condition {fk.jacobian_condition:.3g}); holding the last estimate',
                          'forward kinematics converging again', events)
            self._last_fk = fk
        else:
            fk = self._last_fk

        # ---- feedforward (eqs 34-37 on the model's forces; computed with the demand)
        model = c.feedforward_model
        force = ff_d.axial_force_n
        ff = ff_d.current_a
        self._episode('ff', bool(ff_reason), f'feedforward model {model!r} failed ({ff_reason}); '
                      'feedforward zero',
                      'feedforward model working again', events)

        # ---- coupling compensation: task-space PI on the undemanded DOFs
        thresholds = np.array([c.demanded_threshold_m] * 3 + [c.demanded_threshold_rad] * 3)
        moved = np.abs(pose_d - self._ref_pose)
        moved[3:] = np.abs(_wrap(moved[3:]))
        # A DOF is demanded once the demand has moved it, or moves it (velocity beyond the
        # same threshold per second), so a demand that starts with a velocity is caught at once.
        self._demanded_mask |= (moved > thresholds) | (np.abs(used.twist) > thresholds)
        delta = np.zeros(6)
        dl = np.zeros(6)
        dv = np.zeros(6)
        comp_dofs = np.zeros(6, dtype=bool)
        if c.coupling_compensation and fresh and fk.valid:
            comp_dofs = (~self._demanded_mask if c.compensation_dofs == 'undemanded'
                         else np.ones(6, dtype=bool))
            err = pose_d - fk.pose
            err[3:] = _wrap(err[3:])
            err = np.where(comp_dofs, err, 0.0)
            limits = np.array([c.task_correction_limit_m] * 3
                              + [c.task_correction_limit_rad] * 3)
            # Conditional integration again: hold while any leg saturated in the last step.
            if fk.converged and not self._last_saturated.any():
                self._task_integral = np.clip(self._task_integral
                                              + c.k_task_i_per_s * err * dt_s, -limits, limits)
            self._task_integral = np.where(comp_dofs, self._task_integral, 0.0)
            delta = np.clip(c.k_task_p * err + self._task_integral, -limits, limits)
            jac_d = ff_d.jacobian
            jac = jac_d.copy()
            jac[:, 3:] = jac[:, 3:] @ euler_rate_matrix(pose_d[3:])
            dl = jac @ delta
            # Same proportional gain on the twist error, so the PD ratio (damping) of the
            # leg loop is kept in the compensated directions: nu = k_p,task (V_d - V_est).
            try:
                twist_est = np.linalg.solve(leg_jacobian(p, fk.pose), self._legs[1])
            except np.linalg.LinAlgError:
                twist_est = used.twist
            nu = np.where(comp_dofs, c.k_task_p * (used.twist - twist_est), 0.0)
            dv = jac_d @ nu
        elif not c.coupling_compensation:
            self._task_integral[:] = 0.0

        # ---- feedback (eq 33) and saturation (eq 32)
        if fresh:
            l_m, v_m, _ = self._legs
            out = self._pid.update(ff_d.lengths_m + dl - l_m, ff_d.length_rates_m_s + dv - v_m,
                                   dt_s, offset_a=ff, limit_a=self._limit_a)
            fb = out.output_a
        else:
            fb = np.zeros(6)
            if c.stale_action == 'zero':
                ff = np.zeros(6)
        raw = ff + fb
        total = np.clip(raw, -self._limit_a, self._limit_a)
        saturated = np.abs(raw) > self._limit_a
        self._last_saturated = saturated
        if saturated.any():
            self.saturation_events += 1

        return Command(
            t_s=float(t_s), total_a=total, feedforward_a=ff, feedback_a=fb, saturated=saturated,
            demanded_length_m=ff_d.lengths_m.copy(), demanded_velocity_m_s=(
                ff_d.length_rates_m_s.copy() if demand_valid else np.zeros(6)),
            demanded_force_n=force, length_correction_m=dl, pose_correction=delta,
            compensated_dofs=comp_dofs, feedforward_model=model,
            coupling_compensation=c.coupling_compensation, demand=used,
            demand_valid=demand_valid, legs_fresh=fresh, pose_estimate=fk,
            pid_integral_a=self._pid.integral_a, saturation_events=self.saturation_events,
            rejected_demands=self.rejected_demands, events=tuple(events))

    # ------------------------------------------------------------------ reporting
    @property
    def demanded_dofs(self) -> Tuple[str, ...]:
        """Names of the DOFs the demand has moved since the last reset."""
        return tuple(n for n, m in zip(_DOF_NAMES, self._demanded_mask) if m)
