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

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from stewart_model import kernels
from stewart_model.kinematics import DOF_NAMES
from stewart_model.dynamics import FRICTION_MAX_ITERATIONS
from stewart_model.errors import InvalidInputError
from stewart_model.geometry import Platform

from . import _compiled_step as _cs
from .config import (COMPENSATION_DOFS, FEEDFORWARD_MODELS, STALE_ACTIONS, ControllerConfig,
                     validate_config)
from .pid import PID, PIDGains

__all__ = [
    'FEEDFORWARD_MODELS', 'COMPENSATION_DOFS', 'STALE_ACTIONS',
    'ControllerConfig', 'validate_config', 'Demand', 'LegMeasurement', 'PoseEstimateResult',
    'Command', 'StepOutput', 'Controller', 'Kernel', 'compiled_step', 'load_compiled',
]

#: The compiled step and the named records it works on (:attr:`Controller.kernel`), the public
#: face for compiled loops elsewhere (``stewart_sim.engines.offline`` calls ``compiled_step``
#: from its own ``njit`` loop): ``compiled_step(t_s, pose, twist, accel, length_m,
#: velocity_m_s, have_demand, have_legs, monitor, legs, constants, config, state, output,
#: scratch) -> event bits`` (the fields of :class:`Kernel`, in order).
Kernel = _cs.Kernel
compiled_step = _cs.step

Array = NDArray[np.float64]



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
def _plain_numbers(value: Any) -> str:
    """Show a vector as plain numbers for a status text (no numpy repr), whatever it holds."""
    try:
        return str(np.asarray(value, dtype=float).ravel().tolist())
    except (TypeError, ValueError):
        return repr(value)


class StepOutput:
    """Result of :meth:`Controller.step_arrays`: read-only views of the controller's records.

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

    __slots__ = ('_state', '_output', 'total_a', 'feedforward_a', 'feedback_a', 'saturated',
                 'demanded_length_m', 'demanded_velocity_m_s', 'demanded_force_n',
                 'length_correction_m', 'pose_correction', 'compensated_dofs', 'demand_pose',
                 'demand_twist', 'demand_accel', 'estimate_pose', 'pid_integral_a', 'events')

    def __init__(self, state: np.ndarray, output: np.ndarray) -> None:
        # The scalars are read through one-element views of their fields (as fast as an
        # element of a float array), the vectors are read-only views of the record's fields.
        self._state = {name: state[name] for name in ('estimate_valid', 'fk_converged',
                                                      'fk_iterations', 'fk_residual_m',
                                                      'saturation_events', 'rejected_demands')}
        self._output = {name: output[name] for name in ('t_s', 'demand_valid', 'legs_fresh',
                                                        'estimate_condition')}
        self.total_a = _readonly(output['total_a'][0])
        self.feedforward_a = _readonly(output['feedforward_a'][0])
        self.feedback_a = _readonly(output['feedback_a'][0])
        self.saturated = _readonly(output['saturated'][0].view(np.bool_))
        self.demanded_length_m = _readonly(output['demanded_length_m'][0])
        self.demanded_velocity_m_s = _readonly(output['demanded_velocity_m_s'][0])
        self.demanded_force_n = _readonly(output['demanded_force_n'][0])
        self.length_correction_m = _readonly(output['length_correction_m'][0])
        self.pose_correction = _readonly(output['pose_correction'][0])
        self.compensated_dofs = _readonly(output['compensated'][0].view(np.bool_))
        self.demand_pose = _readonly(output['demand_pose'][0])
        self.demand_twist = _readonly(output['demand_twist'][0])
        self.demand_accel = _readonly(output['demand_accel'][0])
        self.estimate_pose = _readonly(state['estimate'][0])
        self.pid_integral_a = _readonly(state['integral_a'][0])
        self.events: Tuple[str, ...] = ()

    @property
    def t_s(self) -> float:
        """Time of the step [s]."""
        return float(self._output['t_s'][0])

    @property
    def demand_valid(self) -> bool:
        """The demand of this step was accepted."""
        return bool(self._output['demand_valid'][0])

    @property
    def legs_fresh(self) -> bool:
        """Feedback was computed from a current measurement."""
        return bool(self._output['legs_fresh'][0])

    @property
    def estimate_converged(self) -> bool:
        """The last forward-kinematics solve met its tolerance (and is not singular)."""
        return bool(self._state['fk_converged'][0])

    @property
    def estimate_iterations(self) -> int:
        """Newton iterations of the last solve."""
        return int(self._state['fk_iterations'][0])

    @property
    def estimate_residual_m(self) -> float:
        """Largest leg-length residual of the last solve [m]."""
        return float(self._state['fk_residual_m'][0])

    @property
    def estimate_jacobian_condition(self) -> float:
        """Leg-Jacobian condition number at the last solve [-]; NaN unless ``monitor``."""
        return float(self._output['estimate_condition'][0])

    @property
    def estimate_valid(self) -> bool:
        """A first estimate has converged since the last reset."""
        return bool(self._state['estimate_valid'][0])

    @property
    def saturation_events(self) -> int:
        """Steps with a saturated leg since construction."""
        return int(self._state['saturation_events'][0])

    @property
    def rejected_demands(self) -> int:
        """Rejected demands since construction."""
        return int(self._state['rejected_demands'][0])


def load_compiled() -> None:
    """Load the compiled code a :class:`Controller` runs (numba's cache), once per process.

    Importing this module loads the compiled step; this loads the model's entry points too. A
    controller loads them when it is built; a node calls this earlier, while DDS discovery
    connects it to its peers (``run_node``'s ``preload``).
    """
    kernels.ensure_loaded(parts=CONTROLLER_KERNEL_PARTS)


#: The model's kernel groups (``stewart_model.kernels.PARTS``) a controller calls from Python.
CONTROLLER_KERNEL_PARTS = ('fk',)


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
        # Load the model's compiled code it calls now, not on the first steps of a run: the
        # step itself loaded with this module; the condition number of a failed FK from Python.
        kernels.ensure_loaded(platform, CONTROLLER_KERNEL_PARTS)
        self._platform = platform
        self._config = validate_config(config if config is not None
                                       else ControllerConfig.from_params(platform.params))
        self._limit_a = float(platform.actuator.current_limit_a)
        self._legs_table = kernels.leg_table(platform)
        self._ff_constants = _readonly(kernels.pack_platform(platform))
        self._state, self._output, self._scratch = _cs.new_state()
        # The PID keeps its integral in the compiled step's state (set_gains clips it there).
        self._pid = PID(self._gains(self._config), integral_a=self._state['integral_a'][0])
        self._out = StepOutput(self._state, self._output)
        self._apply_config()
        self.reset()

    # ------------------------------------------------------------------ configuration
    @staticmethod
    def _gains(c: ControllerConfig) -> PIDGains:
        return PIDGains(c.kp_a_per_m, c.ki_a_per_m_s, c.kd_a_s_per_m, c.integral_limit_a)

    def _apply_config(self) -> None:
        """Pack the configuration record the compiled step reads (once per change)."""
        self._kernel = _cs.Kernel(self._legs_table, self._ff_constants,
                                  _cs.pack_config(self._config, self._platform), self._state,
                                  self._output, self._scratch)
        self._arguments = _cs.python_arguments(self._kernel)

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
        return self._out.saturation_events

    @property
    def rejected_demands(self) -> int:
        """Rejected demands since construction."""
        return self._out.rejected_demands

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
            self._state['task_integral'] = 0.0
        self._apply_config()
        return new

    def set_feedforward_model(self, model: str) -> None:
        """Select the feedforward model (one of :data:`FEEDFORWARD_MODELS`)."""
        self.reconfigure(feedforward_model=model)

    def reset(self) -> None:
        """Forget all state (integrals, held demand, measurements, estimate, episodes)."""
        _cs.reset(self._state, self._output)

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
        ev = _cs.python_step(t_s, pose, twist, accel, length, velocity, have_demand,
                             have_legs, monitor, *self._arguments)
        out = self._out
        out.events = self._events(ev, t_s, pose, twist, accel, demand) if ev else ()
        return out

    # -- compiled loops ---------------------------------------------------------------------
    @property
    def kernel(self) -> _cs.Kernel:
        """What the compiled step works on, by name, for a compiled loop that calls it itself.

        The last arguments of ``_compiled_step.step`` (``stewart_sim.engines.offline``): the leg
        table, the packed platform, the configuration record (replaced by
        :meth:`reconfigure`: ask again after one), the state, output and scratch records
        (the same arrays for the controller's life).
        """
        return self._kernel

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
    def _events(self, ev: int, t_s: float, pose: Array, twist: Array, accel: Array,
                demand: Optional[Demand]) -> Tuple[str, ...]:
        """Return the texts of the event bits (and the errors of the PID's input check)."""
        if ev & _cs.ERRORS:
            self._raise_input_error(ev)
        st, out, c = self._state[0], self._output[0], self._config
        events = []
        if ev & _cs.EV_TIME_BACK:
            events.append(f'time went back from {out["previous_t_s"]:.6f} s to {t_s:.6f} s: '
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
            cond = float(st['fk_condition'])
            if math.isnan(cond) and np.isfinite(st['fk_jacobian']).all():
                cond = kernels.condition6(st['fk_jacobian'].copy())
            events.append(f'forward kinematics did not converge (residual '
                          f'{st["fk_residual_m"]:.3g} m, condition {cond:.3g}); holding the '
                          'last estimate')
        if ev & (_cs.EV_FK << 1):
            events.append('forward kinematics converging again')
        if ev & _cs.EV_FF:
            events.append(f'feedforward model {c.feedforward_model!r} failed '
                          f'({self._feedforward_reason()}); feedforward zero')
        if ev & (_cs.EV_FF << 1):
            events.append('feedforward model working again')
        return tuple(events)

    def _raise_input_error(self, ev: int) -> None:
        """Raise the InvalidInputError of the PID's input check that ``ev`` reports."""
        out = self._output[0]
        if ev & _cs.ERR_DT:
            raise InvalidInputError(f'dt_s: must be finite and >= 0, got {out["dt_s"]!r}.')
        name, field_name = ((('error_m', 'error_m') if ev & _cs.ERR_E else
                             ('error_rate_m_s', 'error_rate_m_s'))
                            if ev & (_cs.ERR_E | _cs.ERR_ED) else ('offset_a', 'feedforward_a'))
        raise InvalidInputError(f'{name}: must be finite, got {out[field_name].tolist()}.')

    def _feedforward_reason(self) -> str:
        """Why this step's feedforward failed (its ``feedforward_status``), naming the pose."""
        out, model = self._output[0], self._config.feedforward_model
        pose = out['demand_pose'].tolist()
        if out['feedforward_status'] == kernels.ID_NOT_CONVERGED:
            return (f'feedforward ({model}): friction fixed point did not converge in '
                    f'{FRICTION_MAX_ITERATIONS} iterations at pose {pose}.')
        return f'feedforward ({model}): the 6x6 system is singular at pose {pose}.'

    def _demand_reason(self, pose: Array, twist: Array, accel: Array,
                       demand: Optional[Demand]) -> str:
        out, cfg, c = self._output[0], self._kernel.config[0], self._config
        code = int(out['reject_code'])
        if code == _cs.REJ_NON_FINITE:
            shown = ((demand.pose, demand.twist, demand.accel) if demand is not None
                     else (pose, twist, accel))
            pose_s, twist_s, accel_s = (_plain_numbers(v) for v in shown)
            return (f'non-finite or malformed demand (pose {pose_s}, twist {twist_s}, '
                    f'accel {accel_s})')
        pose_list = np.asarray(pose, dtype=float).tolist()
        if code == _cs.REJ_STROKE:
            j = int(out['reject_leg'])
            lo, hi = cfg['demand_min_length_m'], cfg['demand_max_length_m']
            return (f'unreachable demand: leg {j + 1} length {out["reject_value"]:.4f} m '
                    f'outside [{lo:.4f}, {hi:.4f}] m at pose {pose_list}')
        return (f'demand too close to a singularity: Jacobian condition '
                f'{out["reject_value"]:.3g} > {c.demand_condition_limit:.3g} at pose '
                f'{pose_list}')

    # ------------------------------------------------------------------ reporting
    @property
    def demanded_dofs(self) -> Tuple[str, ...]:
        """Names of the DOFs the demand has moved since the last reset."""
        return tuple(n for n, m in zip(DOF_NAMES, self._state['demanded'][0]) if m)
