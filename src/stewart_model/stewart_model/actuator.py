r"""Ball-screw actuator of each leg: motor current <-> axial force (paper eqs 34-37).

Each leg is driven by a motor whose rotor turns the screw relative to the lower
leg body; the nut sits in the upper leg, so one screw turn advances the leg by
the lead ``p^b``. With the screw angle ``theta = 2 pi l_a / p^b`` the torque
balance of rotor + screw about the screw axis is

.. math::

    K_t\,i = T_m = J\,(\ddot\theta + \dot\omega_{spin})
            + F\, r^b \tan(\lambda + \sigma\varphi),
    \qquad \lambda = \arctan\frac{p^b}{2\pi r^b},\;
    \varphi = \arctan\mu^b,

with ``J`` the rotor + screw inertia, ``F`` the axial force on the nut (N,
positive extends the leg) and ``sigma`` the direction of power flow through the
screw-nut contact: ``+1`` when the motor drives the load (``F * v > 0``), ``-1``
when the load back-drives the screw (``F * v < 0``). ``sigma`` is regularised,
``sigma = sgn(F) tanh(v / v_reg)``, so friction vanishes smoothly at rest.

With this choice the power lost in the screw,

.. math:: P_{loss} = (T_m - J\ddot\theta_{abs})\,\dot\theta - F v
                  = F v\left(\frac{\tan(\lambda+\sigma\varphi)}{\tan\lambda} - 1\right)
                  \ge 0,

is never negative. The paper's eq 35 writes ``sgn(v)``; that makes ``P_loss < 0``
(friction producing energy) whenever the load back-drives the screw, so we use
the power-flow sign instead (deviation D-A1 in docs/MODEL.md).

The same law is used by all three inverse-dynamics models and by the plant; it
does not import any kinematics.

Per-leg screw friction: ``actuator.screw_friction_coefficient`` may be one value
or six (one per leg). With six, ``phi`` is a (6,) array and every function here
broadcasts it against the last axis of its inputs (the legs); with one, results
are exactly those of the platform-wide coefficient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidInputError, ParameterError
from .params import ActuatorParams

__all__ = [
    'ActuatorDemand',
    'lead_angle_rad',
    'friction_angle_rad',
    'total_inertia_kg_m2',
    'reflected_inertia_kg',
    'screw_power_sign',
    'screw_torque_arm_m',
    'rotor_inertia_torque_nm',
    'motor_torque_nm',
    'motor_current',
    'axial_force_from_torque_n',
    'axial_force_from_current_n',
    'screw_power_loss_w',
]

ActuatorSource = Union[ActuatorParams, Any]


def _actuator(source: ActuatorSource) -> ActuatorParams:
    """Accept ActuatorParams, PlatformParams or a Platform (with ``.params``)."""
    if isinstance(source, ActuatorParams):
        return source
    if hasattr(source, 'actuator'):
        return source.actuator
    if hasattr(source, 'params') and hasattr(source.params, 'actuator'):
        return source.params.actuator
    raise ParameterError(f'Expected ActuatorParams, PlatformParams or Platform, got '
                         f'{type(source).__name__}.')


def _finite(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    # One sum detects NaN/inf (an overflow of the sum only costs the exact check).
    if not math.isfinite(np.add.reduce(arr, axis=None)) and not np.all(np.isfinite(arr)):
        raise InvalidInputError(f'{name}: must be finite, got {arr!r}.')
    return arr


def _friction_angle(mu: Any) -> Any:
    """``atan(mu^b)``: a float for one coefficient, a (6,) array for six.

    ``math.atan`` value by value, so six equal coefficients give exactly the angle
    of the single one (numpy's vectorised ``arctan`` may round differently).
    """
    if isinstance(mu, (tuple, list, np.ndarray)):
        return np.array([math.atan(float(m)) for m in mu])
    return math.atan(mu)


def torque_kernel(a: ActuatorParams, phi: Any, force: NDArray[np.float64],
                  vel: NDArray[np.float64], acc: NDArray[np.float64],
                  spin: NDArray[np.float64]) -> NDArray[np.float64]:
    """Eqs 35-37 on checked arrays: ``J (2 pi/p l'' + w_spin') + F r tan(lambda + sigma phi)``.

    ``phi`` = ``atan mu^b``, a float or per leg (6,).
    """
    return lead_torque_kernel(a, lead_angle_rad(a), phi, force, vel, acc, spin)


def lead_torque_kernel(a: ActuatorParams, lam: float, phi: Any, force: NDArray[np.float64],
                       vel: NDArray[np.float64], acc: NDArray[np.float64],
                       spin: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`torque_kernel` with the lead angle ``lam`` [rad] given (:func:`lead_angle_rad`).

    The lead angle is a constant of the screw: the compiled feedforward takes it from its
    constants instead of an ``atan`` per leg and sample (also compiled, on floats).
    """
    sigma = np.sign(force) * np.tanh(vel / a.regularisation_velocity_m_s)
    return ((a.rotor_inertia_kg_m2 + a.screw_inertia_kg_m2)
            * (2.0 * math.pi / a.screw_lead_m * acc + spin)
            + force * a.screw_radius_m * np.tan(lam + sigma * phi))


def lead_angle_rad(source: ActuatorSource) -> float:
    """Lead angle ``lambda = atan(p^b / (2 pi r^b))`` [rad] (eq 35)."""
    a = _actuator(source)
    return math.atan(a.screw_lead_m / (2.0 * math.pi * a.screw_radius_m))


def friction_angle_rad(source: ActuatorSource) -> Union[float, NDArray[np.float64]]:
    """Friction angle ``phi = atan(mu^b)`` [rad] (eq 35); (6,) for per-leg ``mu^b``."""
    return _friction_angle(_actuator(source).screw_friction_coefficient)


def total_inertia_kg_m2(source: ActuatorSource) -> float:
    """Rotor + screw inertia about the screw axis [kg m^2]."""
    a = _actuator(source)
    return a.rotor_inertia_kg_m2 + a.screw_inertia_kg_m2


def reflected_inertia_kg(source: ActuatorSource) -> float:
    """Rotor + screw inertia reflected to the leg axis, ``J (2 pi / p^b)^2`` [kg].

    Notes
    -----
    Frictionless value; with screw friction the inertia torque is also
    transmitted through the contact, see :func:`axial_force_from_torque_n`.
    """
    a = _actuator(source)
    return total_inertia_kg_m2(a) * (2.0 * math.pi / a.screw_lead_m) ** 2


def screw_power_sign(source: ActuatorSource, force_n: ArrayLike,
                     velocity_m_s: ArrayLike) -> NDArray[np.float64]:
    """Regularised sign of the power flow through the screw, ``sgn(F) tanh(v / v_reg)``.

    Parameters
    ----------
    source : ActuatorParams or PlatformParams or Platform
    force_n : array_like
        Axial force on the nut [N], positive extends the leg.
    velocity_m_s : array_like
        Actuated length rate [m/s].

    Returns
    -------
    ndarray
        ``sigma`` in [-1, 1]; ``+1`` motor drives the load, ``-1`` load back-drives.
    """
    a = _actuator(source)
    return np.sign(force_n) * np.tanh(np.asarray(velocity_m_s, float)
                                      / a.regularisation_velocity_m_s)


def screw_torque_arm_m(source: ActuatorSource, sigma: ArrayLike) -> NDArray[np.float64]:
    """Screw torque per unit axial force, ``r^b tan(lambda + sigma phi)`` [m] (eq 35).

    ``sigma`` is the power-flow sign (:func:`screw_power_sign`); at ``sigma = 0``
    this is the ideal ``p^b / (2 pi)``.
    """
    a = _actuator(source)
    sigma = np.asarray(sigma, dtype=float)
    lam = math.atan(a.screw_lead_m / (2.0 * math.pi * a.screw_radius_m))
    phi = _friction_angle(a.screw_friction_coefficient)
    return a.screw_radius_m * np.tan(lam + sigma * phi)


def rotor_inertia_torque_nm(source: ActuatorSource, accel_m_s2: ArrayLike,
                            spin_accel_rad_s2: ArrayLike = 0.0) -> NDArray[np.float64]:
    """Torque to accelerate rotor + screw, ``J (2 pi / p^b l'' + w_spin')`` [N m] (eqs 36-37)."""
    a = _actuator(source)
    j_total = a.rotor_inertia_kg_m2 + a.screw_inertia_kg_m2
    accel = np.asarray(accel_m_s2, dtype=float)
    spin_accel = np.asarray(spin_accel_rad_s2, dtype=float)
    return j_total * (2.0 * math.pi / a.screw_lead_m * accel + spin_accel)


def motor_torque_nm(source: ActuatorSource, force_n: ArrayLike, velocity_m_s: ArrayLike,
                    accel_m_s2: ArrayLike = 0.0,
                    spin_accel_rad_s2: ArrayLike = 0.0) -> NDArray[np.float64]:
    """Motor torque needed for an axial force at a leg velocity and acceleration.

    Parameters
    ----------
    source : ActuatorParams or PlatformParams or Platform
    force_n : array_like
        Axial force the screw must apply to the nut [N], positive extends the leg.
    velocity_m_s, accel_m_s2 : array_like
        Actuated length rate [m/s] and acceleration [m/s^2].
    spin_accel_rad_s2 : array_like, optional
        Angular acceleration of the lower leg about its own axis [rad/s^2]; the
        rotor turns with it (eq 36). Default 0.

    Returns
    -------
    ndarray
        Motor torque ``T_m`` [N m], broadcast shape of the inputs.

    Notes
    -----
    Eqs 35-37 with the power-flow sign (module docstring):
    ``T_m = J (2 pi / p^b l'' + w_spin') + F r^b tan(lambda + sigma phi)``.
    """
    a = _actuator(source)
    return torque_kernel(a, _friction_angle(a.screw_friction_coefficient),
                         _finite('force_n', force_n), _finite('velocity_m_s', velocity_m_s),
                         _finite('accel_m_s2', accel_m_s2),
                         _finite('spin_accel_rad_s2', spin_accel_rad_s2))


@dataclass(frozen=True)
class ActuatorDemand:
    """Motor demand for a set of axial forces (all arrays share one shape).

    Attributes
    ----------
    torque_nm : ndarray
        Required motor torque ``T_m`` [N m].
    current_a : ndarray
        Required current ``T_m / K_t`` [A] (eq 34), not limited.
    current_limited_a : ndarray
        ``current_a`` clipped to ``+-current_limit_a`` [A].
    saturated : ndarray of bool
        True where the required current exceeds the limit.
    """

    torque_nm: NDArray[np.float64]
    current_a: NDArray[np.float64]
    current_limited_a: NDArray[np.float64]
    saturated: NDArray[np.bool_]


def motor_current(source: ActuatorSource, force_n: ArrayLike, velocity_m_s: ArrayLike,
                  accel_m_s2: ArrayLike = 0.0,
                  spin_accel_rad_s2: ArrayLike = 0.0) -> ActuatorDemand:
    """Motor current for axial forces (eqs 34-37), with saturation reported.

    Parameters
    ----------
    source, force_n, velocity_m_s, accel_m_s2, spin_accel_rad_s2
        As :func:`motor_torque_nm`.

    Returns
    -------
    ActuatorDemand
        Torque, required and limited current, saturation flag.

    Notes
    -----
    Eq 34: ``c_i = T_m / K_t``.
    """
    a = _actuator(source)
    torque = torque_kernel(a, _friction_angle(a.screw_friction_coefficient),
                           _finite('force_n', force_n), _finite('velocity_m_s', velocity_m_s),
                           _finite('accel_m_s2', accel_m_s2),
                           _finite('spin_accel_rad_s2', spin_accel_rad_s2))
    current = torque / a.torque_constant_nm_per_a
    limit = a.current_limit_a
    return ActuatorDemand(torque_nm=torque, current_a=current,
                          current_limited_a=np.minimum(np.maximum(current, -limit), limit),
                          saturated=np.abs(current) > limit)


def _check_backdrivable(a: ActuatorParams) -> None:
    lam = math.atan(a.screw_lead_m / (2.0 * math.pi * a.screw_radius_m))
    phi = np.atleast_1d(_friction_angle(a.screw_friction_coefficient))
    for k, ph in enumerate(phi.tolist()):
        if not lam > ph:
            where = f'[{k}]' if phi.shape[0] == 6 else ''
            raise ParameterError(
                f'actuator.screw_friction_coefficient{where}: the screw is self-locking '
                f'(friction angle {ph:.4g} rad >= lead angle {lam:.4g} rad); the current -> '
                'force map is not defined. Need mu^b < p^b / (2 pi r^b).')


def axial_force_from_torque_n(source: ActuatorSource, torque_nm: ArrayLike,
                              velocity_m_s: ArrayLike, accel_m_s2: ArrayLike = 0.0,
                              spin_accel_rad_s2: ArrayLike = 0.0) -> NDArray[np.float64]:
    """Axial force on the nut produced by a motor torque (inverse of :func:`motor_torque_nm`).

    Parameters
    ----------
    source : ActuatorParams or PlatformParams or Platform
    torque_nm : array_like
        Motor torque [N m].
    velocity_m_s, accel_m_s2, spin_accel_rad_s2 : array_like
        As :func:`motor_torque_nm`.

    Returns
    -------
    ndarray
        Axial force [N], positive extends the leg.

    Raises
    ------
    ParameterError
        The screw is self-locking (``mu^b >= tan(lambda)``): not back-drivable.

    Notes
    -----
    ``F = (T_m - J theta'') / (r^b tan(lambda + sigma phi))`` with
    ``sigma = sgn(T_m - J theta'') tanh(v / v_reg)``; since ``lambda > phi`` the
    denominator is positive, so ``sgn(F) = sgn(T_m - J theta'')`` and the round
    trip with :func:`motor_torque_nm` is exact.
    """
    a = _actuator(source)
    _check_backdrivable(a)
    torque = _finite('torque_nm', torque_nm)
    vel = _finite('velocity_m_s', velocity_m_s)
    net = torque - rotor_inertia_torque_nm(a, _finite('accel_m_s2', accel_m_s2),
                                      _finite('spin_accel_rad_s2', spin_accel_rad_s2))
    sigma = screw_power_sign(a, net, vel)
    return net / screw_torque_arm_m(a, sigma)


def axial_force_from_current_n(source: ActuatorSource, current_a: ArrayLike,
                               velocity_m_s: ArrayLike, accel_m_s2: ArrayLike = 0.0,
                               spin_accel_rad_s2: ArrayLike = 0.0) -> NDArray[np.float64]:
    """Axial force from motor current (eq 34 then :func:`axial_force_from_torque_n`).

    The current is used as given (the drive, not this function, limits it).
    """
    a = _actuator(source)
    torque = a.torque_constant_nm_per_a * _finite('current_a', current_a)
    return axial_force_from_torque_n(a, torque, velocity_m_s, accel_m_s2, spin_accel_rad_s2)


def screw_power_loss_w(source: ActuatorSource, force_n: ArrayLike,
                       velocity_m_s: ArrayLike) -> NDArray[np.float64]:
    """Power dissipated in the screw-nut contact [W] (>= 0).

    Parameters
    ----------
    source : ActuatorParams or PlatformParams or Platform
    force_n : array_like
        Axial force on the nut [N].
    velocity_m_s : array_like
        Actuated length rate [m/s].

    Returns
    -------
    ndarray
        ``(T_m - J theta''_abs) theta' - F v`` [W]: shaft power into the screw minus
        power delivered to the nut.
    """
    a = _actuator(source)
    force = _finite('force_n', force_n)
    vel = _finite('velocity_m_s', velocity_m_s)
    sigma = screw_power_sign(a, force, vel)
    shaft_speed_rad_s = 2.0 * math.pi / a.screw_lead_m * vel
    return force * screw_torque_arm_m(a, sigma) * shaft_speed_rad_s - force * vel
