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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .actuator import screw_torque_arm_m, total_inertia_kg_m2
from .dynamics import (exact_friction_generalised_force, exact_generalised_inertia_force,
                       exact_joint_reactions, exact_terms, mechanical_energy)
from .errors import InvalidInputError, ParameterError, SingularConfigurationError
from .geometry import Platform
from .kinematics import twist_to_pose_rates

__all__ = [
    'PlantConfig',
    'PlantState',
    'PlantOutputs',
    'PlantModel',
    'plant_acceleration',
    'plant_state_derivative',
    'plant_energy',
    'end_stop_force_n',
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlantConfig:
    """Numerical settings of the plant.

    Attributes
    ----------
    dt_s : float
        Default step [s] (1 ms).
    substeps : int
        RK4 substeps per step (>= 1).
    end_stop_stiffness_n_per_m : float
        Spring rate of each end stop [N/m]. 2e7 N/m: 1 mm penetration at 20 kN
        (above the 30 A force); with ~525 kg per leg the contact mode is ~31 Hz,
        ``omega dt = 0.2`` at 1 ms, well inside RK4's stability region.
    end_stop_damping_n_s_per_m : float
        Damping of each end stop [N s/m]; 1.4e5 is about 0.7 of critical for 525 kg.
    friction_passes : int
        Fixed-point passes that make joint-friction magnitudes and the screw's
        power-flow sign consistent with the accelerations (>= 1). Friction is
        ~c/l ~ 0.3 % of the load, so each pass gains ~3 decades; 3 is ample.
    limit_current : bool
        Clip the input to ``+-actuator.current_limit_a`` as the drive would.
    """

    dt_s: float = 1e-3
    substeps: int = 1
    end_stop_stiffness_n_per_m: float = 2.0e7
    end_stop_damping_n_s_per_m: float = 1.4e5
    friction_passes: int = 3
    limit_current: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt_s) and self.dt_s > 0.0):
            raise ParameterError(f'PlantConfig.dt_s: must be > 0, got {self.dt_s!r}.')
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ParameterError(f'PlantConfig.substeps: must be an integer >= 1, '
                                 f'got {self.substeps!r}.')
        if int(self.friction_passes) != self.friction_passes or self.friction_passes < 1:
            raise ParameterError(f'PlantConfig.friction_passes: must be an integer >= 1, '
                                 f'got {self.friction_passes!r}.')
        for name in ('end_stop_stiffness_n_per_m', 'end_stop_damping_n_s_per_m'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f'PlantConfig.{name}: must be >= 0, got {v!r}.')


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
    l = np.asarray(lengths_m, float)
    v = np.asarray(rates_m_s, float)
    k, c = config.end_stop_stiffness_n_per_m, config.end_stop_damping_n_s_per_m
    over = l - platform.max_length_m
    under = platform.min_length_m - l
    f_hi = np.where(over > 0.0, np.minimum(0.0, -k * over - c * v), 0.0)
    f_lo = np.where(under > 0.0, np.maximum(0.0, k * under - c * v), 0.0)
    return f_hi + f_lo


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
    P = np.asarray(pose, float)
    lead = P.shape[:-1]
    P = P.reshape(-1, 6)
    V = np.asarray(twist, float).reshape(-1, 6)
    I = np.asarray(currents_a, float)
    if I.shape[-1:] != (6,) or not np.all(np.isfinite(I)):
        raise InvalidInputError(f'currents_a: expected 6 finite currents per sample, got {I!r}.')
    I = np.broadcast_to(I.reshape(-1, 6), P.shape)
    if V.shape != P.shape:
        raise InvalidInputError(f'twist: expected shape {P.shape} like pose, got {V.shape}.')
    N = P.shape[0]

    act = platform.actuator
    limit = act.current_limit_a
    saturated = np.abs(I) > limit
    if cfg.limit_current:
        I = np.clip(I, -limit, limit)
    torque = act.torque_constant_nm_per_a * I

    terms = exact_terms(platform, P, V)               # raises InvalidInputError on NaN
    kin = terms.kin
    probes = np.zeros((N, 7, 6))
    probes[:, 1:, :] = np.eye(6)
    q_plat, q_legs, bodies = exact_generalised_inertia_force(platform, terms, probes)
    q = q_plat + q_legs
    h = q[:, 0]
    mass = np.swapaxes(q[:, 1:] - h[:, None], 1, 2)   # column k = Q(e_k) - Q(0)
    body0 = {k: v[:, 0] for k, v in bodies.items()}
    body_d = {k: v[:, 1:] - v[:, :1] for k, v in bodies.items()}

    jl = terms.leg_jacobian
    ldot = kin.length_rates_m_s
    f_stop = end_stop_force_n(platform, kin.lengths_m, ldot, cfg)
    m_r = total_inertia_kg_m2(act) * 2.0 * math.pi / act.screw_lead_m   # torque per l''
    v_reg = act.regularisation_velocity_m_s
    jf = platform.joint_friction
    joint_friction = jf.spherical_m > 0.0 or jf.universal_m > 0.0
    screw_friction = act.screw_friction_coefficient > 0.0
    passes = cfg.friction_passes if (joint_friction or screw_friction) else 1

    q_fric = np.zeros((N, 6))
    tau_s = np.zeros((N, 1, 6, 3))
    tau_u = np.zeros((N, 1, 6, 3))
    t_net = torque - m_r * terms.lddot0                # first guess of the power-flow sign
    for _ in range(passes):
        sigma = np.sign(t_net) * np.tanh(ldot / v_reg)
        k_sigma = 1.0 / screw_torque_arm_m(act, sigma)
        m_tot = mass + np.einsum('nik,ni,nij->nkj', jl, k_sigma * m_r, jl)
        rhs = (np.einsum('nik,ni->nk', jl, k_sigma * (torque - m_r * terms.lddot0) + f_stop)
               - h + q_fric)
        try:
            accel = np.linalg.solve(m_tot, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise SingularConfigurationError('plant: singular mass matrix.') from None
        lddot = np.einsum('nij,nj->ni', jl, accel) + terms.lddot0
        t_net = torque - m_r * lddot
        f_screw = k_sigma * t_net
        if joint_friction:
            b = {k: body0[k] + np.einsum('nk,nk...->n...', accel, body_d[k])
                 for k in ('f_lower', 'f_upper', 'tau_lower', 'tau_upper')}
            b = {k: v[:, None] for k, v in b.items()}
            f_b, f_t = exact_joint_reactions(platform, terms, b, (f_screw + f_stop)[:, None],
                                             tau_s, tau_u)
            qf, tau_s, tau_u = exact_friction_generalised_force(platform, terms, f_b, f_t)
            q_fric = qf[:, 0]

    def sh(a: Array) -> Array:
        return a.reshape(lead + a.shape[1:])

    return {'accel': sh(accel), 'screw_force_n': sh(f_screw), 'end_stop_force_n': sh(f_stop),
            'lengths_m': sh(kin.lengths_m), 'length_rates_m_s': sh(ldot),
            'currents_a': sh(I), 'current_saturated': sh(saturated)}


def plant_state_derivative(platform: Platform, state: ArrayLike, currents_a: ArrayLike,
                           config: Optional[PlantConfig] = None) -> Array:
    """``d/dt (pose, twist)`` for a state vector (12,) or (N, 12); for RK4 and solve_ivp."""
    x = np.asarray(state, float)
    pose, twist = x[..., :6], x[..., 6:]
    acc = plant_acceleration(platform, pose, twist, currents_a, config)['accel']
    return np.concatenate([twist_to_pose_rates(pose, twist), acc], axis=-1)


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
    """

    platform: Platform
    pose: Optional[ArrayLike] = None
    twist: Optional[ArrayLike] = None
    config: PlantConfig = field(default_factory=PlantConfig)
    time_s: float = 0.0

    def __post_init__(self) -> None:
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

    @property
    def state(self) -> PlantState:
        """Current :class:`PlantState` (copies)."""
        return PlantState(time_s=self._t, pose=self._x[:6].copy(), twist=self._x[6:].copy())

    @property
    def state_vector(self) -> Array:
        """Current state ``(pose, twist)`` as a (12,) copy."""
        return self._x.copy()

    def derivative(self, state: ArrayLike, currents_a: ArrayLike) -> Array:
        """State derivative (12,) at ``state`` for held ``currents_a``."""
        return plant_state_derivative(self.platform, state, currents_a, self.config)

    def step(self, currents_a: ArrayLike, dt_s: Optional[float] = None) -> PlantState:
        """Advance by ``dt_s`` (default ``config.dt_s``) with currents held [A].

        Returns
        -------
        PlantState
            State at the end of the step.
        """
        i = np.array(currents_a, dtype=float).reshape(6)
        if not np.all(np.isfinite(i)):
            raise InvalidInputError(f'currents_a: must be finite, got {i}.')
        dt = self.config.dt_s if dt_s is None else float(dt_s)
        if not (math.isfinite(dt) and dt > 0.0):
            raise InvalidInputError(f'dt_s: must be > 0, got {dt_s!r}.')
        h = dt / self.config.substeps
        x = self._x
        f = self.derivative
        for _ in range(self.config.substeps):
            k1 = f(x, i)
            k2 = f(x + 0.5 * h * k1, i)
            k3 = f(x + 0.5 * h * k2, i)
            k4 = f(x + h * k3, i)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self._x = x
        self._t += dt
        self._currents = i
        self._outputs = None
        return self.state

    def outputs(self) -> PlantOutputs:
        """Outputs at the current state with the last applied currents (cached)."""
        if self._outputs is None:
            res = plant_acceleration(self.platform, self._x[:6], self._x[6:], self._currents,
                                     self.config)
            self._outputs = PlantOutputs(
                time_s=self._t, pose=self._x[:6].copy(), twist=self._x[6:].copy(),
                accel=res['accel'], lengths_m=res['lengths_m'],
                length_rates_m_s=res['length_rates_m_s'], screw_force_n=res['screw_force_n'],
                end_stop_force_n=res['end_stop_force_n'], currents_a=res['currents_a'],
                current_saturated=res['current_saturated'])
        return self._outputs

    def energy_j(self) -> float:
        """Mechanical energy incl. rotor spin at the current state [J]."""
        return float(plant_energy(self.platform, self._x[:6], self._x[6:]))
