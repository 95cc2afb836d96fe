"""Forward dynamics of the exact model: the plant the simulator integrates.

State ``x = (pose, twist)``: pose ``(x, y, z, roll, pitch, yaw)`` [m, rad] (``z``
heave from ``z_p0``) and world twist ``u = (v_p, omega)`` [m/s, rad/s]. Input:
six motor currents [A], held constant over a step (zero-order hold).

Equations of motion (Kane, generalised speeds ``u``)::

    (M(q) + J_l^T diag(k_sigma m_r) J_l) u' =
        J_l^T (k_sigma (K_t i - m_r l''_0) + F_stop) - h(q, u) + Q_fric

* ``M``, ``h``: generalised inertia matrix and bias (velocity products and
  gravity) of platform + 12 leg bodies, taken from the SAME code as the exact
  inverse dynamics: ``Q(u') = M u' + h`` is evaluated at ``u' = 0`` and at the
  six unit accelerations (:func:`stewart_model.dynamics.exact_generalised_inertia_force`).
* Actuator (:mod:`stewart_model.actuator`): rotor + screw torque balance
  ``J theta'' = K_t i - F r tan(lambda + sigma phi)``, ``theta = 2 pi l / p``,
  so the screw force is ``F = k_sigma (K_t i - m_r l'')`` with
  ``k_sigma = 1 / (r tan(lambda + sigma phi))``, ``m_r = J 2 pi / p`` and
  ``l'' = J_l u' + l''_0``. With ``mu = 0``, ``k_sigma m_r = J (2 pi/p)^2`` is the
  reflected inertia. ``sigma = sgn(T_net) tanh(l'/v_reg)`` (power-flow sign,
  regularised by ``actuator.regularisation_velocity_m_s``). The leg-spin
  coupling of the rotor (eq 36) is neglected here.
* ``Q_fric``: joint friction torques ``c |reaction| dir_reg(w_rel)`` (regularised
  by ``joint_friction.regularisation_velocity_rad_s``); the reactions depend on
  ``u'`` and ``F``, so they are made consistent by a short fixed-point loop
  (``PlantConfig.friction_passes``, starting from zero friction at every
  evaluation so the right-hand side is a pure function of state and input).
* ``F_stop``: end stops, a one-sided spring-damper on the actuated length beyond
  the stroke limits, acting along the leg (it never pulls).

Integration: fixed-step classical RK4 (default 1 ms, optional substeps); the
pose is propagated with the Euler-rate map (singular only at pitch = +-90 deg).
:class:`PlantModel` (and :class:`PlantBatch`, many plants at once) runs one
sample per step through the same kernels compiled by numba (:mod:`.kernels`);
:func:`plant_acceleration` is the numpy path (batches of states, ``solve_ivp``
references), written separately and held to the compiled one by the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics.energy import mechanical_energy
from .dynamics.exact import ExactState, exact_state, friction_pass, loads_at
from .errors import InvalidInputError, ParameterError, SingularConfigurationError
from .geometry import Platform
# The settings and per-leg laws live below this module and the kernels (re-exported here).
from .plant_terms import (BACKENDS, OUTPUT_ROWS, ActuatorConstants, PlantConfig,  # noqa: F401
                          actuator_constants, end_stop_leg, euler_rates_kernel, soft_limit_leg)
from .kinematics import as_poses, as_twists, twist_to_pose_rates, unbatch

__all__ = [
    'PlantConfig',
    'PlantState',
    'PlantOutputs',
    'PlantModel',
    'PlantBatch',
    'PLANT_KERNEL_PARTS',
    'plant_acceleration',
    'plant_state_derivative',
    'plant_energy',
    'end_stop_force_n',
    'soft_limit_leg',
    'encoder_readings',
    'OUTPUT_ROWS',
]

#: The model's kernel groups (``kernels.PARTS``) a :class:`PlantModel` calls (its step, outputs
#: and encoder readings); :class:`PlantBatch` adds ``plant_batch``.
PLANT_KERNEL_PARTS = ('plant',)

Array = NDArray[np.float64]






@dataclass(frozen=True)
class PlantState:
    """Plant state at ``time_s``: pose (6,) [m, rad] and world twist (6,) [m/s, rad/s]."""

    time_s: float
    pose: Array
    twist: Array


@dataclass(frozen=True, eq=False)
class PlantOutputs:
    """Everything the simulator publishes, at the current state.

    Attributes
    ----------
    time_s : float
    pose, twist, accel : ndarray (6,)
        True motion of ``p``: pose, world twist, world acceleration.
    lengths_m, length_rates_m_s : ndarray (6,)
        Actuated leg lengths [m] and rates [m/s] (what the encoders measure).
    screw_force_n : ndarray (6,)
        Axial force of each screw on its nut [N].
    end_stop_force_n : ndarray (6,)
        End-stop force along each leg [N] (0 inside the stroke).
    currents_a : ndarray (6,)
        Currents applied (after the drive limit) [A].
    current_saturated : ndarray of bool (6,)
    """

    time_s: float
    pose: Array
    twist: Array
    accel: Array
    lengths_m: Array
    length_rates_m_s: Array
    screw_force_n: Array
    end_stop_force_n: Array
    currents_a: Array
    current_saturated: NDArray[np.bool_]


def end_stop_force_n(platform: Platform, lengths_m: ArrayLike, rates_m_s: ArrayLike,
                     config: PlantConfig) -> Array:
    """One-sided spring-damper end stops on the actuated length [N], along the leg.

    Beyond ``max_length_m``: ``min(0, -k d - c l')``; below ``min_length_m``:
    ``max(0, k d - c l')``, ``d`` the penetration; zero inside the stroke.
    """
    return end_stop_kernel(np.asarray(lengths_m, float), np.asarray(rates_m_s, float),
                           platform.min_length_m, platform.max_length_m,
                           config.end_stop_stiffness_n_per_m, config.end_stop_damping_n_s_per_m)






def end_stop_kernel(length: Array, v: Array, l_min: float, l_max: float, k: float, c: float
                     ) -> Array:
    """:func:`end_stop_force_n` on arrays."""
    return end_stop_leg(length, v, l_min, l_max, k, c, np.where, np.minimum, np.maximum)


def _stop_forces(platform: Platform, length: Array, ldot: Array, cfg: PlantConfig) -> Array:
    """:func:`end_stop_force_n` of lengths (N, 6): exactly zero while all are in the stroke."""
    if np.all(length >= platform.min_length_m) and np.all(length <= platform.max_length_m):
        return np.zeros_like(length)
    return end_stop_force_n(platform, length, ldot, cfg)




def _plant_solve(platform: Platform, st: ExactState, currents: Array, cfg: PlantConfig,
                 ac: ActuatorConstants) -> Tuple[Array, Array, Array]:
    """Forward dynamics at a batch of states (N): accel, screw force, end-stop force.

    ``currents`` are already limited. Solves
    ``(M + J_l^T diag(k_sigma m_r) J_l) u' = J_l^T (k_sigma (K_t i - m_r l''_0) + F_stop)
    - h + Q_fric`` with the screw's power-flow sign and the joint-friction torques
    made consistent by ``cfg.friction_passes`` fixed-point passes started from
    zero friction (so the result is a pure function of state and input).
    """
    dc = st.dc
    Jt = st.Jt                                       # J_l^T: (N, 6 twists, 6 legs)
    ldot, lddot0, length = st.ldot, st.lddot0, st.length
    f_stop = _stop_forces(platform, length, ldot, cfg)
    torque = ac.k_t * currents
    M, h = st.M, st.h
    joint_friction = dc.any_friction
    passes = cfg.friction_passes if (joint_friction or ac.screw_friction) else 1
    drive = torque - ac.m_r * lddot0
    t_net = drive                                    # first guess of the power-flow sign
    q_fric: Any = 0.0
    torques = None
    spin_sign = np.tanh(ldot / ac.v_reg)
    for k in range(passes):
        k_sigma = 1.0 / (ac.r_b * np.tan(ac.lam + np.sign(t_net) * spin_sign * ac.phi))
        m_tot = M + np.matmul(Jt * (k_sigma * ac.m_r)[..., None, :], np.swapaxes(Jt, -1, -2))
        base = np.matmul(Jt, (k_sigma * drive + f_stop)[..., None])[..., 0] - h
        try:
            accel = np.linalg.solve(m_tot, (base + q_fric)[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise SingularConfigurationError('plant: singular mass matrix.') from None
        lddot = np.matmul(accel[..., None, :], Jt)[..., 0, :] + lddot0
        t_net = torque - ac.m_r * lddot
        f_screw = k_sigma * t_net
        if joint_friction and k < passes - 1:      # the last pass's friction would be unused
            _, torques, q_fric = friction_pass(st, loads_at(st, accel), f_screw + f_stop,
                                               torques)
    return accel, f_screw, f_stop


def _limited(platform: Platform, currents: Array,
             cfg: PlantConfig) -> Tuple[Array, NDArray[np.bool_]]:
    limit = platform.actuator.current_limit_a
    saturated = np.abs(currents) > limit
    if cfg.limit_current:
        currents = np.minimum(np.maximum(currents, -limit), limit)
    return currents, saturated


def plant_acceleration(platform: Platform, pose: ArrayLike, twist: ArrayLike,
                       currents_a: ArrayLike, config: Optional[PlantConfig] = None
                       ) -> dict:
    """Platform acceleration for a state and motor currents (forward dynamics).

    Parameters
    ----------
    platform : Platform
    pose, twist : array_like, shape (6,) or (N, 6)
    currents_a : array_like, shape (6,) or (N, 6)
        Motor currents [A] (limited to the drive limit if ``config.limit_current``).
    config : PlantConfig, optional

    Returns
    -------
    dict
        ``accel`` (..., 6) world ``(a_p, omega_dot)``; ``screw_force_n``,
        ``end_stop_force_n``, ``lengths_m``, ``length_rates_m_s``, ``currents_a``
        (..., 6); ``current_saturated`` (..., 6) bool.

    Raises
    ------
    InvalidInputError
        Bad shape or non-finite input.
    SingularConfigurationError
        Singular mass matrix (cannot happen for positive masses away from a leg
        Jacobian singularity).
    """
    cfg = config or PlantConfig()
    P, lead = as_poses(pose)
    V = as_twists(twist, P)
    current = np.asarray(currents_a, float)
    if current.shape[-1:] != (6,) or not np.all(np.isfinite(current)):
        raise InvalidInputError(
            f'currents_a: expected 6 finite currents per sample, got {current!r}.')
    current = np.broadcast_to(current.reshape(-1, 6), P.shape)
    current, saturated = _limited(platform, current, cfg)
    st = exact_state(platform, P, V)
    accel, f_screw, f_stop = _plant_solve(platform, st, current, cfg, actuator_constants(platform))

    def sh(a: NDArray[Any]) -> NDArray[Any]:
        return unbatch(a, lead)

    return {'accel': sh(accel), 'screw_force_n': sh(f_screw), 'end_stop_force_n': sh(f_stop),
            'lengths_m': sh(st.length), 'length_rates_m_s': sh(st.ldot),
            'currents_a': sh(current), 'current_saturated': sh(saturated)}








def plant_state_derivative(platform: Platform, state: ArrayLike, currents_a: ArrayLike,
                           config: Optional[PlantConfig] = None) -> Array:
    """``d/dt (pose, twist)`` for a state vector (12,) or (N, 12); for RK4 and solve_ivp."""
    x = np.asarray(state, float)
    pose, twist = x[..., :6], x[..., 6:]
    acc = plant_acceleration(platform, pose, twist, currents_a, config)['accel']
    return np.concatenate([twist_to_pose_rates(pose, twist), acc], axis=-1)


def encoder_readings(output_array: Array, offsets_m: Array, quantum_m: float, dt_s: float,
                     last_counts: Array, first: bool, readings: Array) -> None:
    """Leg sensor readings from :meth:`PlantModel.output_array`, compiled, into ``readings``.

    Parameters
    ----------
    output_array : ndarray (10, 6)
        Rows :data:`OUTPUT_ROWS`.
    offsets_m : ndarray (6,)
        Encoder zero offsets [m], added to the true length before quantisation.
    quantum_m : float
        Length per encoder count [m]; 0 for an ideal length sensor (and the true rate).
    dt_s : float
        Time between two readings [s] (the velocity is the count difference over it).
    last_counts : ndarray (6,)
        Counts of the last reading, updated in place (lengths for ``quantum_m = 0``).
    first : bool
        First reading: velocity 0.
    readings : ndarray (3, 6)
        Written: length [m], velocity [m/s], force [N] (screw + end stop: the load cell).

    Notes
    -----
    Counts round half to even, as ``np.round``. ``stewart_sim.plant.core`` documents the
    sensor model and adds the optional noise.
    """
    global _ENCODER
    if _ENCODER is None:
        from . import kernels              # numba: imported (and loaded) when first used
        _ENCODER = kernels.encoder_readings
    _ENCODER(output_array, offsets_m, quantum_m, dt_s, last_counts, first, readings)


_ENCODER: Any = None


def plant_energy(platform: Platform, pose: ArrayLike, twist: ArrayLike) -> Array:
    """Mechanical energy of the plant incl. rotor + screw spin [J] (no end-stop springs)."""
    return mechanical_energy(platform, pose, twist, include_actuator_inertia=True)


@dataclass
class PlantModel:
    """Fixed-step RK4 simulation of the exact model driven by motor currents.

    Parameters
    ----------
    platform : Platform
    pose, twist : array_like (6,), optional
        Initial state (default: neutral pose, at rest).
    config : PlantConfig, optional
    time_s : float
        Initial time [s].

    Notes
    -----
    Deterministic and free of global state: the derivative is a pure function
    of state and input, the currents are held over each step (zero-order hold).
    A step is one compiled call on a workspace allocated once; the state-dependent
    terms (kinematics, ``M``, ``h``, partial velocities) of the current state are
    kept there, so :meth:`outputs` and the first RK4 stage of the next step share
    them (the same numbers either way).
    """

    platform: Platform
    pose: Optional[ArrayLike] = None
    twist: Optional[ArrayLike] = None
    config: PlantConfig = field(default_factory=PlantConfig)
    time_s: float = 0.0

    def __post_init__(self) -> None:
        self._h = self.config.dt_s / self.config.substeps
        from . import kernels              # numba import and compile only when used
        if self.config.backend == 'compiled':
            kernels.ensure_loaded(self.platform, PLANT_KERNEL_PARTS)
            self._jit = kernels
        else:                                # the same functions, run by CPython
            self._jit = kernels.interpreted()
        self._legs = self._jit.leg_table(self.platform)
        self._consts = self._jit.pack_platform(self.platform, self.config)
        # Every intermediate of a step lives here (nothing is allocated per step); it also
        # keeps the state terms of the last state, shared by outputs() and the next step's
        # first RK4 stage.
        self._ws = self._jit.plant_workspace()
        self.reset(np.zeros(6) if self.pose is None else self.pose,
                   np.zeros(6) if self.twist is None else self.twist, self.time_s)

    def reset(self, pose: ArrayLike, twist: Optional[ArrayLike] = None,
              time_s: float = 0.0) -> None:
        """Set the state (pose (6,), twist (6,) world) and the time [s]."""
        p = np.array(pose, dtype=float).reshape(6)
        v = np.zeros(6) if twist is None else np.array(twist, dtype=float).reshape(6)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise InvalidInputError(f'PlantModel.reset: non-finite state pose={p}, twist={v}.')
        self._x = np.concatenate([p, v])
        self._t = float(time_s)
        self._currents = np.zeros(6)
        self._outputs: Optional[PlantOutputs] = None
        self._rows: Optional[Array] = None

    @property
    def state(self) -> PlantState:
        """Current :class:`PlantState` (copies)."""
        return PlantState(time_s=self._t, pose=self._x[:6].copy(), twist=self._x[6:].copy())

    @property
    def current_time_s(self) -> float:
        """Time of the current state [s] (``time_s`` is the initial time)."""
        return self._t

    @property
    def state_vector(self) -> Array:
        """Current state ``(pose, twist)`` as a (12,) copy."""
        return self._x.copy()

    def derivative(self, state: ArrayLike, currents_a: ArrayLike) -> Array:
        """State derivative (12,) at ``state`` for held ``currents_a``.

        Evaluated on the numpy path (:func:`plant_state_derivative`), independently of the
        step's compiled functions: the reference an integrator such as ``solve_ivp`` can
        hold the RK4 step to.
        """
        x = np.asarray(state, dtype=float).reshape(12)
        i = np.asarray(currents_a, dtype=float).reshape(6)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(i))):
            raise InvalidInputError(f'PlantModel.derivative: non-finite state {x} or currents '
                                    f'{i}.')
        return plant_state_derivative(self.platform, x, i, self.config)

    def step(self, currents_a: ArrayLike, dt_s: Optional[float] = None) -> PlantState:
        """Advance by ``dt_s`` (default ``config.dt_s``) with currents held [A].

        Returns
        -------
        PlantState
            State at the end of the step.
        """
        self.advance(currents_a, dt_s)
        return self.state

    def advance(self, currents_a: ArrayLike, dt_s: Optional[float] = None,
                outputs: bool = False) -> None:
        """:meth:`step` without building the returned :class:`PlantState`.

        With ``outputs`` the outputs at the new state are evaluated in the same compiled
        call (what :meth:`output_array` and :meth:`outputs` then return).

        Raises
        ------
        InvalidInputError
            Non-finite currents, a bad ``dt_s``, or a non-finite state after the step (the
            state is then unchanged).
        SingularConfigurationError
            Singular mass matrix.
        """
        i = np.array(currents_a, dtype=float).reshape(6)
        if dt_s is None:
            dt, h = self.config.dt_s, self._h
        else:
            dt = float(dt_s)
            if not (math.isfinite(dt) and dt > 0.0):
                raise InvalidInputError(f'dt_s: must be > 0, got {dt_s!r}.')
            h = dt / self.config.substeps
        rows = None
        if outputs:
            rows = np.empty((len(OUTPUT_ROWS), 6))
            status = self._jit.plant_advance_outputs(
                self._x, i, h, self.config.substeps, self._legs, self._consts, self._ws, rows)
        else:
            status = self._jit.plant_advance(self._x, i, h, self.config.substeps, self._legs,
                                             self._consts, self._ws)
        if status != 0:
            self._raise(status, i, h)
        self._t += dt
        self._currents = i
        self._outputs = None
        self._rows = rows

    def compiled_arrays(self) -> Tuple[Array, float, int, Array, Array, Array]:
        """Return what the compiled step works on, for a compiled loop that calls it itself.

        ``(state (12,), h [s], substeps, leg table, packed platform, workspace)``: the
        arguments of the plant step (``kernels.plant_advance_outputs_kernel``) that a drive's
        step (``stewart_sim.plant.drive_kernel``) takes before its own.
        The state is advanced in place; :meth:`adopt_compiled_steps` then brings the rest of
        the model up to date.
        """
        return self._x, self._h, self.config.substeps, self._legs, self._consts, self._ws

    def adopt_compiled_steps(self, time_s: float, drive_out: Array, applied_a: Array,
                             copy: bool = True) -> None:
        """Take over the result of compiled drive steps made on :meth:`compiled_arrays`.

        ``time_s`` [s] the time those steps' ``t += dt`` reached, ``drive_out`` the drive
        step's array of the last one (its first rows the outputs: copied, or kept without
        ``copy`` when the caller hands over a fresh array), ``applied_a`` its currents [A].
        """
        self._t = float(time_s)
        self._currents = np.array(applied_a, dtype=float)
        self._outputs = None
        rows = drive_out[:len(OUTPUT_ROWS)]
        self._rows = rows.copy() if copy else rows

    def raise_status(self, status: int, currents_a: Array) -> None:
        """Raise the error of a failed compiled plant step (``kernels.PLANT_*``)."""
        self._raise(status, currents_a, self._h)

    def _raise(self, status: int, currents: Array, h: float) -> None:
        """Raise the error of a compiled status code (``kernels.PLANT_*``)."""
        if status == 1:
            raise InvalidInputError(f'currents_a: must be finite, got {currents}.')
        if status == 2:
            raise SingularConfigurationError('plant: singular mass matrix.')
        raise InvalidInputError(f'PlantModel.step: non-finite state after the step from '
                                f'{self._x} (dt {h:g} s too large for the end stops?).')

    def output_array(self) -> Array:
        """Return the outputs at the current state as one (10, 6) array.

        Rows :data:`OUTPUT_ROWS` (``current_saturated`` as 0/1, the last row zeros); fresh
        after every step, never written again (cached).
        """
        if self._rows is None:
            rows = np.empty((len(OUTPUT_ROWS), 6))
            status = self._jit.plant_outputs(self._x, self._currents, self._legs,
                                             self._consts, self._ws, rows)
            if status != 0:
                self._raise(status, self._currents, self._h)
            self._rows = rows
        return self._rows

    def outputs(self) -> PlantOutputs:
        """Return the outputs at the current state with the last applied currents (cached)."""
        if self._outputs is None:
            rows = self.output_array()
            # The fields are rows of one fresh array. Built as the frozen dataclass's
            # __init__ would set them (it has no __post_init__), without its per-field
            # object.__setattr__: this runs once per step of a simulation.
            out = object.__new__(PlantOutputs)
            out.__dict__.update(
                time_s=self._t, pose=rows[7], twist=rows[8], accel=rows[0],
                lengths_m=rows[1], length_rates_m_s=rows[2], screw_force_n=rows[3],
                end_stop_force_n=rows[4], currents_a=rows[5],
                current_saturated=rows[6] != 0.0)
            self._outputs = out
        return self._outputs

    def energy_j(self) -> float:
        """Mechanical energy incl. rotor spin at the current state [J]."""
        return float(plant_energy(self.platform, self._x[:6], self._x[6:]))


class PlantBatch:
    """``N`` plants, each with its own platform (as-built legs), stepped as one batch.

    Parameters
    ----------
    platforms : sequence of Platform
        One per plant (e.g. draws of :func:`stewart_model.asbuilt.draw_as_built`); every
        per-leg and platform parameter may differ.
    config : PlantConfig, optional
        Shared numerical settings (``backend`` must be ``compiled``).
    poses, twists : array_like (N, 6) or (6,), optional
        Initial states (default: neutral pose, at rest).
    threads : int >= 1, optional
        The plants stepped on that many threads at once (at most one per plant), in
        contiguous chunks, each thread with its own workspace. None: the CPUs this process
        may use (``os.sched_getaffinity``), but one thread below
        :attr:`MIN_PLANTS_PER_THREADED_STEP` plants.

    Notes
    -----
    One compiled call steps the plants of a chunk in turn, each with the arithmetic of a
    single :class:`PlantModel` step (its leg table and constants, the same compiled
    functions), so plant ``n`` of a batch follows ``PlantModel(platforms[n], ...)`` bit for
    bit whatever the number of threads (a test). What a batch saves is the per-step Python
    of ``N`` models: the per-plant cost falls towards the compiled step's, divided by the
    threads. A step is atomic: if any plant fails (non-finite current, singular mass
    matrix, non-finite state) no plant advances and the error names them.
    """

    #: Fewest plants a batch splits over threads when ``threads`` is None (below it the
    #: hand-over to the pool costs more than a second thread saves; docs/PERFORMANCE.md).
    MIN_PLANTS_PER_THREADED_STEP = 32

    def __init__(self, platforms: Sequence[Platform], config: Optional[PlantConfig] = None,
                 poses: Optional[ArrayLike] = None, twists: Optional[ArrayLike] = None,
                 threads: Optional[int] = None) -> None:
        from . import kernels              # numba import and compile only when used
        from . import _threads
        given = _threads.check_threads(threads, 'PlantBatch: threads', ParameterError)
        self.platforms = tuple(platforms)
        if not self.platforms:
            raise ParameterError('PlantBatch: needs at least one platform, got none.')
        self.config = config or PlantConfig()
        if self.config.backend != 'compiled':
            raise ParameterError(f'PlantBatch: runs compiled only; PlantConfig.backend is '
                                 f'{self.config.backend!r} (valid: \'compiled\').')
        self._jit = kernels
        kernels.ensure_loaded(self.platforms[0], (*PLANT_KERNEL_PARTS, 'plant_batch'))
        self._legs = np.ascontiguousarray(np.stack([kernels.leg_table(p) for p in self.platforms]))
        self._consts = np.ascontiguousarray(
            np.stack([kernels.pack_platform(p, self.config) for p in self.platforms]))
        n = len(self.platforms)
        self._threads = _threads
        self._workers, self._bounds = _threads.plan(given, n, self.MIN_PLANTS_PER_THREADED_STEP)
        self._ws = [kernels.plant_workspace() for _ in range(self._workers)]  # one a thread
        self._status = np.zeros(n, dtype=np.int64)
        self.reset(np.zeros(6) if poses is None else poses, twists)

    @property
    def size(self) -> int:
        """Number of plants ``N``."""
        return len(self.platforms)

    def reset(self, poses: ArrayLike, twists: Optional[ArrayLike] = None,
              time_s: float = 0.0) -> None:
        """Set every state: poses and twists (N, 6) or (6,) for all; the time [s]."""
        n = self.size
        p = np.broadcast_to(np.asarray(poses, dtype=float), (n, 6))
        v = (np.zeros((n, 6)) if twists is None
             else np.broadcast_to(np.asarray(twists, dtype=float), (n, 6)))
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise InvalidInputError('PlantBatch.reset: non-finite poses or twists.')
        self._x = np.ascontiguousarray(np.concatenate([p, v], axis=1))
        self._t = float(time_s)
        self._currents = np.zeros((n, 6))
        self._rows: Optional[Array] = None

    @property
    def threads(self) -> int:
        """Number of threads a step runs on."""
        return self._workers

    @property
    def time_s(self) -> float:
        """Time of the current states [s]."""
        return self._t

    @property
    def states(self) -> Array:
        """States ``(pose, twist)`` (N, 12) (a copy)."""
        return self._x.copy()

    def _check(self, bad: int, what: str) -> None:
        if bad:
            which = np.flatnonzero(self._status).tolist()
            codes = {1: 'non-finite current', 2: 'singular mass matrix',
                     3: 'non-finite state (dt too large for the end stops?)'}
            detail = '; '.join(f'plant {k}: {codes.get(int(self._status[k]), "?")}'
                               for k in which[:5])
            exc = (SingularConfigurationError if all(self._status[k] == 2 for k in which)
                   else InvalidInputError)
            raise exc(f'PlantBatch.{what}: {len(which)} of {self.size} plants failed '
                      f'({detail}{"; ..." if len(which) > 5 else ""}); no plant advanced.')

    def step(self, currents_a: ArrayLike, dt_s: Optional[float] = None,
             outputs: bool = False) -> None:
        """Advance every plant by ``dt_s`` (default ``config.dt_s``) with its currents held.

        Parameters
        ----------
        currents_a : array_like (N, 6)
            Motor currents [A] per plant (limited as ``config.limit_current`` says).
        dt_s : float, optional
        outputs : bool
            Also evaluate the outputs at the new states in the same call (then
            :meth:`outputs` only returns them).
        """
        i = np.array(currents_a, dtype=float)
        if i.shape != (self.size, 6):
            raise InvalidInputError(f'PlantBatch.step: currents_a must have shape '
                                    f'({self.size}, 6), got {i.shape}.')
        dt = self.config.dt_s if dt_s is None else float(dt_s)
        if not (math.isfinite(dt) and dt > 0.0):
            raise InvalidInputError(f'dt_s: must be > 0, got {dt_s!r}.')
        x = self._x.copy()
        rows = np.empty((self.size, len(OUTPUT_ROWS), 6)) if outputs else np.empty((1, 1, 1))
        h, substeps = dt / self.config.substeps, self.config.substeps

        def chunk(j: int, start: int, stop: int) -> int:
            return int(self._jit.plant_advance_batch(
                x, i, h, substeps, self._legs, self._consts, self._ws[j], self._status, rows,
                outputs, start, stop))

        bad = sum(self._threads.run_chunks(chunk, self._bounds, self._workers))
        self._check(bad, 'step')
        self._x = x
        self._t += dt
        self._currents = i
        self._rows = rows if outputs else None

    def output_array(self) -> Array:
        """Return the outputs of every plant at the current states, (N, 10, 6).

        Rows :data:`OUTPUT_ROWS` (as :meth:`PlantModel.output_array`; cached).
        """
        if self._rows is None:
            rows = np.empty((self.size, len(OUTPUT_ROWS), 6))

            def chunk(j: int, start: int, stop: int) -> int:
                return int(self._jit.plant_outputs_batch(
                    self._x, self._currents, self._legs, self._consts, self._ws[j],
                    self._status, rows, start, stop))

            bad = sum(self._threads.run_chunks(chunk, self._bounds, self._workers))
            self._check(bad, 'output_array')
            self._rows = rows
        return self._rows

    def outputs(self) -> PlantOutputs:
        """:class:`PlantOutputs` of all plants: every array field with a leading (N,)."""
        r = self.output_array()
        return PlantOutputs(time_s=self._t, pose=r[:, 7], twist=r[:, 8], accel=r[:, 0],
                            lengths_m=r[:, 1], length_rates_m_s=r[:, 2],
                            screw_force_n=r[:, 3], end_stop_force_n=r[:, 4],
                            currents_a=r[:, 5], current_saturated=r[:, 6] != 0.0)
