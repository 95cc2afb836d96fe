r"""Feedforward-feedback controller of the six leg currents (paper section 4), without ROS.

One :class:`Controller` per platform; call :meth:`Controller.step` once per control step with
the demanded motion and the measured legs, and get a :class:`Command`:

.. math::

    c_i = \operatorname{clip}(c_i^{(f)} + c_i^{(b)}, \pm c_{max}) \qquad \text{(eq 32)}

* ``c^(f)``: inverse kinematics of the demand (eqs 15-24), inverse dynamics of the selected
  model (``none`` = zero, ``rigid``, ``enhanced`` = the paper's eqs 25-31, ``enhanced_paper`` =
  eqs 26-27 as printed, ``exact``) and the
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

The law runs as one compiled function per step (:mod:`stewart_control._compiled_step`) on
arrays allocated once per controller. :meth:`Controller.step_arrays` returns those arrays
(:class:`StepOutput`, valid until the next call) without allocating anything, for loops that
step the controller at 1 kHz; :meth:`Controller.step` copies them into a :class:`Command`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from stewart_model import kernels
from stewart_model.actuator import motor_current
from stewart_model.dynamics import inverse_dynamics
from stewart_model.feedforward import FEEDFORWARD_MODELS as _feedforward_models
from stewart_model.errors import InvalidInputError, ParameterError, StewartError
from stewart_model.forward_kinematics import SINGULAR_CONDITION_THRESHOLD
from stewart_model.geometry import Platform
from stewart_model.kinematics import DOF_NAMES
from stewart_model.params import PlatformParams

from . import _compiled_step as _cs
from .pid import PID, PIDGains

__all__ = [
    'FEEDFORWARD_MODELS', 'COMPENSATION_DOFS', 'STALE_ACTIONS',
    'ControllerConfig', 'validate_config', 'Demand', 'LegMeasurement', 'PoseEstimateResult',
    'Command', 'StepOutput', 'Controller',
]

Array = NDArray[np.float64]

#: Valid feedforward models (the model's one list; ``none`` gives zero feedforward current).
FEEDFORWARD_MODELS: Tuple[str, ...] = _feedforward_models
#: Which pose-error components the coupling compensation acts on.
COMPENSATION_DOFS: Tuple[str, ...] = ('undemanded', 'all')
#: What the controller commands while the leg measurements are stale.
STALE_ACTIONS: Tuple[str, ...] = ('feedforward', 'zero')

_DOF_NAMES = DOF_NAMES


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
        """Return a validated copy with some fields changed (unknown names: ParameterError)."""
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


def _as6(x: Any) -> Optional[Array]:
    """(6,) float array (values not checked: the compiled step does it), None if malformed."""
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (6,) else None


def _readonly(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


_ZEROS6 = _readonly(np.zeros(6))
_NAN6 = _readonly(np.full(6, math.nan))   # stands for a malformed input: rejected as non-finite
# Compiled model code of each feedforward model (``exact`` runs on its own path).
_MODEL_CODES = {name: (kernels.COMPILED_MODELS.index(name) if name in kernels.COMPILED_MODELS
                       else _cs.MODEL_EXACT) for name in FEEDFORWARD_MODELS}
assert set(FEEDFORWARD_MODELS) - set(kernels.COMPILED_MODELS) == {'exact'}


def _plain_numbers(value: Any) -> str:
    """Show a vector as plain numbers for a status text (no numpy repr), whatever it holds."""
    try:
        return str(np.asarray(value, dtype=float).ravel().tolist())
    except (TypeError, ValueError):
        return repr(value)


class StepOutput:
    """Result of :meth:`Controller.step_arrays`: read-only views of the controller's arrays.

    **Valid until the next call** of ``step_arrays``/``step`` (or ``reset``) on the same
    controller, which overwrites them in place: copy what must be kept. One instance per
    controller; no array is allocated per step.

    Attributes
    ----------
    total_a : ndarray (6,)
        Commanded current ``c_i`` after saturation [A] (eq 32).
    feedforward_a, feedback_a : ndarray (6,)
        ``c^(f)`` and ``c^(b)`` before saturation [A].
    saturated : ndarray of bool (6,)
        Where ``c^(f) + c^(b)`` was clipped at the current limit.
    demanded_length_m, demanded_velocity_m_s : ndarray (6,)
        Inverse kinematics of the demand used [m, m/s] (without the compensation; the
        velocity is zero while a demand is held).
    demanded_force_n : ndarray (6,)
        Axial forces of the feedforward model [N].
    length_correction_m, pose_correction : ndarray (6,)
        Coupling compensation: ``dl`` [m] and the task-space correction ``delta`` [m, rad].
    compensated_dofs : ndarray of bool (6,)
    demand_pose, demand_twist, demand_accel : ndarray (6,)
        The demand used (the held one, at rest, when the input was rejected).
    estimate_pose : ndarray (6,)
        Forward-kinematics pose estimate [m, rad] (the last converged one).
    pid_integral_a : ndarray (6,)
        PID integral current [A].
    events : tuple of str
        Episode starts/ends of this step; ``()`` on almost every step.

    Scalars (properties, read from the arrays when asked): ``t_s``, ``demand_valid``,
    ``legs_fresh``, ``estimate_converged``, ``estimate_iterations``, ``estimate_residual_m``,
    ``estimate_jacobian_condition`` (exact on steps called with ``monitor=True``, NaN on the
    others), ``estimate_valid``, ``saturation_events``, ``rejected_demands``.
    """

    __slots__ = ('_s', 'total_a', 'feedforward_a', 'feedback_a', 'saturated',
                 'demanded_length_m', 'demanded_velocity_m_s', 'demanded_force_n',
                 'length_correction_m', 'pose_correction', 'compensated_dofs', 'demand_pose',
                 'demand_twist', 'demand_accel', 'estimate_pose', 'pid_integral_a', 'events')

    def __init__(self, s: Array, r: Array, f: NDArray[np.bool_]) -> None:
        self._s = s
        self.total_a = _readonly(r[_cs.R_TOTAL])
        self.feedforward_a = _readonly(r[_cs.R_FF])
        self.feedback_a = _readonly(r[_cs.R_FB])
        self.saturated = _readonly(f[_cs.F_SAT])
        self.demanded_length_m = _readonly(r[_cs.R_DEM_L])
        self.demanded_velocity_m_s = _readonly(r[_cs.R_DEM_V])
        self.demanded_force_n = _readonly(r[_cs.R_DEM_F])
        self.length_correction_m = _readonly(r[_cs.R_DL])
        self.pose_correction = _readonly(r[_cs.R_DELTA])
        self.compensated_dofs = _readonly(f[_cs.F_COMP])
        self.demand_pose = _readonly(r[_cs.R_U_POSE])
        self.demand_twist = _readonly(r[_cs.R_U_TWIST])
        self.demand_accel = _readonly(r[_cs.R_U_ACCEL])
        self.estimate_pose = _readonly(r[_cs.R_EST])
        self.pid_integral_a = _readonly(r[_cs.R_INTEG])
        self.events: Tuple[str, ...] = ()

    @property
    def t_s(self) -> float:
        """Time of the step [s]."""
        return float(self._s[_cs.S_T_S])

    @property
    def demand_valid(self) -> bool:
        """The demand of this step was accepted."""
        return bool(self._s[_cs.S_DEMAND_VALID])

    @property
    def legs_fresh(self) -> bool:
        """Feedback was computed from a current measurement."""
        return bool(self._s[_cs.S_FRESH])

    @property
    def estimate_converged(self) -> bool:
        """The last forward-kinematics solve met its tolerance (and is not singular)."""
        return bool(self._s[_cs.S_FK_CONV])

    @property
    def estimate_iterations(self) -> int:
        """Newton iterations of the last solve."""
        return int(self._s[_cs.S_FK_IT])

    @property
    def estimate_residual_m(self) -> float:
        """Largest leg-length residual of the last solve [m]."""
        return float(self._s[_cs.S_FK_RES])

    @property
    def estimate_jacobian_condition(self) -> float:
        """Leg-Jacobian condition number at the last solve [-]; NaN unless ``monitor``."""
        return float(self._s[_cs.S_COND_OUT])

    @property
    def estimate_valid(self) -> bool:
        """A first estimate has converged since the last reset."""
        return bool(self._s[_cs.S_EST_VALID])

    @property
    def saturation_events(self) -> int:
        """Steps with a saturated leg since construction."""
        return int(self._s[_cs.S_SAT_EVENTS])

    @property
    def rejected_demands(self) -> int:
        """Rejected demands since construction."""
        return int(self._s[_cs.S_REJECTED])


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

    The step runs as one compiled function (:mod:`stewart_control._compiled_step`) on state and
    output arrays allocated here once; :meth:`step_arrays` is the allocation-free entry point
    for loops that step the controller at 1 kHz, :meth:`step` a wrapper that copies the result
    into a :class:`Command`.
    """

    def __init__(self, platform: Platform, config: Optional[ControllerConfig] = None) -> None:
        # Load the model's compiled code now, not on the first steps of a run.
        kernels.ensure_loaded(platform)
        self._platform = platform
        self._config = validate_config(config if config is not None
                                       else ControllerConfig.from_params(platform.params))
        self._limit_a = float(platform.actuator.current_limit_a)
        self._legs_table = kernels.leg_table(platform)
        # Encoder zero offsets the controller believes in (a calibrated platform file): the
        # measured lengths are corrected before any use (zeros: nothing to do).
        self._encoder_offsets_m = np.asarray(platform.encoder_offsets_m, dtype=float)
        self._has_offsets = bool(np.any(self._encoder_offsets_m != 0.0))
        self._corrected_m = np.zeros(6)
        self._ff_constants = _readonly(kernels.pack_feedforward_constants(platform))
        self._s, self._r, self._m, self._f, self._w = _cs.new_state()
        # The PID's integral is the compiled step's integral row (set_gains clips it in place).
        self._pid = PID(self._gains(self._config))
        self._pid._integral_a = self._r[_cs.R_INTEG]
        self._out = StepOutput(self._s, self._r, self._f)
        self._ff_reason = ''
        self._apply_config()
        self.reset()

    # ------------------------------------------------------------------ configuration
    @staticmethod
    def _gains(c: ControllerConfig) -> PIDGains:
        return PIDGains(c.kp_a_per_m, c.ki_a_per_m_s, c.kd_a_s_per_m, c.integral_limit_a)

    def _apply_config(self) -> None:
        """Return the configuration vector the compiled step reads (built once per change)."""
        c, p = self._config, self._platform
        v = np.zeros(_cs.N_CONFIG)
        v[_cs.C_KP], v[_cs.C_KI], v[_cs.C_KD] = c.kp_a_per_m, c.ki_a_per_m_s, c.kd_a_s_per_m
        v[_cs.C_ILIM] = c.integral_limit_a
        v[_cs.C_COMP_ON] = float(c.coupling_compensation)
        v[_cs.C_COMP_ALL] = float(c.compensation_dofs == 'all')
        v[_cs.C_THR_M], v[_cs.C_THR_RAD] = c.demanded_threshold_m, c.demanded_threshold_rad
        v[_cs.C_KTP], v[_cs.C_KTI] = c.k_task_p, c.k_task_i_per_s
        v[_cs.C_LIM_M], v[_cs.C_LIM_RAD] = c.task_correction_limit_m, c.task_correction_limit_rad
        v[_cs.C_TIMEOUT] = c.legstate_timeout_s
        v[_cs.C_STALE_ZERO] = float(c.stale_action == 'zero')
        v[_cs.C_NOMINAL_DT] = c.nominal_dt_s
        v[_cs.C_LO] = p.min_length_m + c.demand_stroke_margin_m
        v[_cs.C_HI] = p.max_length_m - c.demand_stroke_margin_m
        v[_cs.C_COND_LIMIT] = c.demand_condition_limit
        v[_cs.C_FK_TOL], v[_cs.C_FK_MAXIT] = c.fk_tolerance_m, c.fk_max_iterations
        v[_cs.C_CURRENT_LIMIT] = self._limit_a
        v[_cs.C_MODEL] = _MODEL_CODES[c.feedforward_model]
        # forward_kinematics' defaults, and its singularity threshold
        v[_cs.C_FK_STEP_M], v[_cs.C_FK_STEP_RAD] = 0.1, 0.2
        v[_cs.C_FK_SINGULAR] = SINGULAR_CONDITION_THRESHOLD
        self._c = _readonly(v)
        self._exact = c.feedforward_model == 'exact'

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

    @property
    def saturation_events(self) -> int:
        """Steps with at least one saturated leg since construction."""
        return int(self._s[_cs.S_SAT_EVENTS])

    @property
    def rejected_demands(self) -> int:
        """Rejected demands since construction."""
        return int(self._s[_cs.S_REJECTED])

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
            self._r[_cs.R_TASK] = 0.0
        self._apply_config()
        return new

    def set_feedforward_model(self, model: str) -> None:
        """Select the feedforward model (one of :data:`FEEDFORWARD_MODELS`)."""
        self.reconfigure(feedforward_model=model)

    def reset(self) -> None:
        """Forget all state (integrals, held demand, measurements, estimate, episodes)."""
        _cs.reset(self._s, self._r, self._m)
        self._ff_reason = ''

    # ------------------------------------------------------------------ the step
    def step_arrays(self, t_s: float, pose: Optional[Array], twist: Optional[Array] = None,
                    accel: Optional[Array] = None, length_m: Optional[Array] = None,
                    velocity_m_s: Optional[Array] = None, force_n: Optional[Array] = None,
                    monitor: bool = True) -> StepOutput:
        """One control step on arrays, without allocating: the 1 kHz entry point.

        Parameters
        ----------
        t_s : float
            Time of the step [s], as in :meth:`step`.
        pose, twist, accel : ndarray (6,) of float64, or None
            Demanded motion [m, rad], [m/s, rad/s], [m/s^2, rad/s^2]; ``pose=None``: no demand
            this step (the last valid one is held at rest); ``twist``/``accel`` None: zero.
        length_m, velocity_m_s : ndarray (6,) of float64, or None
            Measured legs [m, m/s]; ``length_m=None``: no measurement this step.
        force_n : ndarray (6,), optional
            Measured axial forces [N]; not used by the law (accepted for symmetry).
        monitor : bool
            Compute the exact Jacobian condition number of the pose estimate this step (for
            publishing it); False skips it (the demand check and the estimate's singularity
            check stay exact, see docs/CONTROLLER.md).

        Returns
        -------
        StepOutput
            The controller's output arrays, **overwritten by the next call**.

        Raises
        ------
        TypeError
            An array is not a 1-D float64 array (no conversion is made on this path).
        InvalidInputError
            As :meth:`step`.

        Notes
        -----
        Values are checked in the compiled step (a non-finite or wrongly sized demand is
        rejected, a measurement ignored), as :meth:`step` does.
        """
        have_demand = pose is not None
        if pose is None:
            pose = _ZEROS6
        if twist is None:
            twist = _ZEROS6
        if accel is None:
            accel = _ZEROS6
        have_legs = length_m is not None
        if length_m is None:
            length_m = _ZEROS6
        if velocity_m_s is None:
            velocity_m_s = _NAN6 if have_legs else _ZEROS6
        return self._run(t_s, pose, twist, accel, length_m, velocity_m_s, have_demand,
                         have_legs, monitor, None)

    def _run(self, t_s: float, pose: Array, twist: Array, accel: Array, length: Array,
             velocity: Array, have_demand: bool, have_legs: bool, monitor: bool,
             demand: Optional[Demand]) -> StepOutput:
        s, r, m, f = self._s, self._r, self._m, self._f
        if self._has_offsets and have_legs and length.shape == (6,):
            np.subtract(length, self._encoder_offsets_m, out=self._corrected_m)
            length = self._corrected_m
        if self._exact:
            ev = _cs.demand_phase(t_s, pose, twist, accel, have_demand, self._legs_table,
                                  self._ff_constants, self._c, s, r, m, self._w)
            if s[_cs.S_NEED_FF]:
                self._exact_feedforward()
            ev |= _cs.feedback_phase(t_s, length, velocity, have_legs, monitor,
                                     self._legs_table, self._ff_constants, self._c, s, r, m, f)
        else:
            ev = _cs.step(t_s, pose, twist, accel, length, velocity, have_demand, have_legs,
                          monitor, self._legs_table, self._ff_constants, self._c, s, r, m, f,
                          self._w)
        out = self._out
        out.events = self._events(ev, t_s, pose, twist, accel, demand) if ev else ()
        return out

    # -- compiled loops ---------------------------------------------------------------------
    def kernel_arrays(self) -> Tuple[Any, ...]:
        """Return what the compiled step works on, for a compiled loop that calls it itself.

        ``(leg table, feedforward constants, configuration, s, r, m, f, w, encoder offsets
        [m], has offsets, corrected-length buffer)``: the last arguments of
        ``_compiled_step.step`` and what :meth:`step_arrays` subtracts from the measured
        lengths first (``stewart_sim.offline``). Not for the ``exact`` feedforward (computed
        here between the step's two phases).
        """
        if self._exact:
            raise ValueError("kernel_arrays: the 'exact' feedforward has no compiled step")
        return (self._legs_table, self._ff_constants, self._c, self._s, self._r, self._m,
                self._f, self._w, self._encoder_offsets_m, self._has_offsets,
                self._corrected_m)

    def step_events(self, ev: int, t_s: float, pose: Array, twist: Array,
                    accel: Array) -> Tuple[str, ...]:
        """Return the texts of a compiled step's event bits ``ev`` (and set them as its output's).

        For a compiled loop that stopped after a step with events; raises what
        :meth:`step_arrays` raises for that step.
        """
        self._out.events = self._events(ev, t_s, pose, twist, accel, None) if ev else ()
        return self._out.events

    @property
    def last_total_a(self) -> Array:
        """Total currents of the last step [A] (read-only; overwritten by the next step)."""
        return self._out.total_a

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
            A copy of :meth:`step_arrays`' output (the estimate's condition number included).
        """
        pose: Optional[Array]
        twist: Optional[Array]
        accel: Optional[Array]
        length: Optional[Array]
        velocity: Optional[Array]
        if demand is None:
            pose = twist = accel = _ZEROS6
        else:
            pose, twist, accel = _as6(demand.pose), _as6(demand.twist), _as6(demand.accel)
            if pose is None or twist is None or accel is None:
                pose = twist = accel = _NAN6
        if legs is None:
            length = velocity = _ZEROS6
        else:
            length, velocity = _as6(legs.length_m), _as6(legs.velocity_m_s)
            if length is None or velocity is None:
                length = velocity = _NAN6
        out = self._run(float(t_s), pose, twist, accel, length, velocity, demand is not None,
                        legs is not None, True, demand)
        c = self._config
        return Command(
            t_s=float(t_s), total_a=out.total_a.copy(), feedforward_a=out.feedforward_a.copy(),
            feedback_a=out.feedback_a.copy(), saturated=out.saturated.copy(),
            demanded_length_m=out.demanded_length_m.copy(),
            demanded_velocity_m_s=out.demanded_velocity_m_s.copy(),
            demanded_force_n=out.demanded_force_n.copy(),
            length_correction_m=out.length_correction_m.copy(),
            pose_correction=out.pose_correction.copy(),
            compensated_dofs=out.compensated_dofs.copy(), feedforward_model=c.feedforward_model,
            coupling_compensation=c.coupling_compensation,
            demand=Demand(out.demand_pose.copy(), out.demand_twist.copy(),
                          out.demand_accel.copy()),
            demand_valid=out.demand_valid, legs_fresh=out.legs_fresh,
            pose_estimate=PoseEstimateResult(
                pose=out.estimate_pose.copy(), converged=out.estimate_converged,
                iterations=out.estimate_iterations, residual_m=out.estimate_residual_m,
                jacobian_condition=out.estimate_jacobian_condition, valid=out.estimate_valid),
            pid_integral_a=out.pid_integral_a.copy(), saturation_events=out.saturation_events,
            rejected_demands=out.rejected_demands, events=out.events)

    # ------------------------------------------------------------------ rare paths
    def _exact_feedforward(self) -> None:
        """Compute the ``exact`` model's forces and currents for the demand used (interpreted)."""
        r, s = self._r, self._s
        pose, twist, accel = (r[_cs.R_U_POSE].copy(), r[_cs.R_U_TWIST].copy(),
                              r[_cs.R_U_ACCEL].copy())
        try:
            force = np.asarray(inverse_dynamics(self._platform, pose, twist, accel,
                                                'exact').axial_force_n, dtype=float)
            current = motor_current(self._platform, force, r[_cs.R_RATES].copy(),
                                    r[_cs.R_ACC].copy(), r[_cs.R_SPIN].copy()).current_a
        except StewartError as err:
            r[_cs.R_DEM_F] = 0.0
            r[_cs.R_FF] = 0.0
            s[_cs.S_FF_FAIL] = 1.0
            self._ff_reason = str(err)
            return
        r[_cs.R_DEM_F] = force
        r[_cs.R_FF] = current

    def _events(self, ev: int, t_s: float, pose: Array, twist: Array, accel: Array,
                demand: Optional[Demand]) -> Tuple[str, ...]:
        """Return the texts of the event bits (and the errors of the PID's input check)."""
        s, r, c = self._s, self._r, self._config
        if ev & _cs.ERRORS:
            if ev & _cs.ERR_DT:
                raise InvalidInputError(f'dt_s: must be finite and >= 0, got {s[_cs.S_DT]!r}.')
            name, row = ((('error_m', _cs.R_E) if ev & _cs.ERR_E else
                          ('error_rate_m_s', _cs.R_ED)) if ev & (_cs.ERR_E | _cs.ERR_ED)
                         else ('offset_a', _cs.R_FF))
            raise InvalidInputError(f'{name}: must be finite, got {r[row].tolist()}.')
        events = []
        if ev & _cs.EV_TIME_BACK:
            events.append(f'time went back from {s[_cs.S_PREV_T]:.6f} s to {t_s:.6f} s: '
                          'controller reset')
        if ev & _cs.EV_DEMAND:
            events.append(f'{self._demand_reason(pose, twist, accel, demand)}; holding the '
                          'last valid demand at rest')
        if ev & (_cs.EV_DEMAND << 1):
            events.append('valid demands again')
        if ev & _cs.EV_LEGS:
            events.append('non-finite or malformed leg measurement ignored')
        if ev & (_cs.EV_LEGS << 1):
            events.append('leg measurements valid again')
        if ev & _cs.EV_STALE:
            action = 'feedforward only' if c.stale_action == 'feedforward' else 'zero current'
            events.append(f'no valid leg measurement for more than {c.legstate_timeout_s:g} s: '
                          f'feedback stopped, {action}')
        if ev & (_cs.EV_STALE << 1):
            events.append('leg measurements fresh again: feedback resumed')
        if ev & _cs.EV_FK:
            cond = float(s[_cs.S_FK_COND])
            fk_j = self._m[_cs.M_FK_J]
            if math.isnan(cond) and np.isfinite(fk_j).all():
                cond = kernels.condition6(fk_j)
            events.append(f'forward kinematics did not converge (residual '
                          f'{s[_cs.S_FK_RES]:.3g} m, condition {cond:.3g}); holding the last '
                          'estimate')
        if ev & (_cs.EV_FK << 1):
            events.append('forward kinematics converging again')
        if ev & _cs.EV_FF:
            model = c.feedforward_model
            reason = (self._ff_reason if self._exact else
                      f'feedforward ({model}): the 6x6 system is singular at pose '
                      f'{r[_cs.R_U_POSE].tolist()}.')
            events.append(f'feedforward model {model!r} failed ({reason}); feedforward zero')
        if ev & (_cs.EV_FF << 1):
            events.append('feedforward model working again')
        return tuple(events)

    def _demand_reason(self, pose: Array, twist: Array, accel: Array,
                       demand: Optional[Demand]) -> str:
        s, c = self._s, self._config
        code = int(s[_cs.S_REJ_CODE])
        if code == _cs.REJ_NON_FINITE:
            shown = ((demand.pose, demand.twist, demand.accel) if demand is not None
                     else (pose, twist, accel))
            pose_s, twist_s, accel_s = (_plain_numbers(v) for v in shown)
            return (f'non-finite or malformed demand (pose {pose_s}, twist {twist_s}, '
                    f'accel {accel_s})')
        pose_list = np.asarray(pose, dtype=float).tolist()
        if code == _cs.REJ_STROKE:
            j = int(s[_cs.S_REJ_LEG])
            lo, hi = self._c[_cs.C_LO], self._c[_cs.C_HI]
            return (f'unreachable demand: leg {j + 1} length {s[_cs.S_REJ_VALUE]:.4f} m outside '
                    f'[{lo:.4f}, {hi:.4f}] m at pose {pose_list}')
        return (f'demand too close to a singularity: Jacobian condition '
                f'{s[_cs.S_REJ_VALUE]:.3g} > {c.demand_condition_limit:.3g} at pose {pose_list}')

    # ------------------------------------------------------------------ reporting
    @property
    def demanded_dofs(self) -> Tuple[str, ...]:
        """Names of the DOFs the demand has moved since the last reset."""
        return tuple(n for n, m in zip(_DOF_NAMES, self._r[_cs.R_MASK]) if m)
