r"""Rotations: roll-pitch-yaw, Euler-rate maps and quaternions.

Convention (paper eqs 17, 19): the orientation of the platform is
``rpy = (alpha, beta, gamma)`` (roll about x, pitch about y, yaw about z) and

.. math:: R = R_z(\gamma) R_y(\beta) R_x(\alpha)

maps platform coordinates to world coordinates (``x_world = R @ x_platform``).
The paper's ``R_{p,o}^T`` is our ``R``. Angular velocity ``omega`` and
acceleration are world-frame vectors,

.. math:: \omega = E(rpy)\,\dot{rpy}, \qquad
          \dot\omega = E\,\ddot{rpy} + \dot E\,\dot{rpy},

with ``E = [R_z R_y e_x, R_z e_y, e_z]`` (singular at ``|beta| = 90 deg``).
Quaternions are ``(x, y, z, w)`` as in ROS ``geometry_msgs/Quaternion``.

All functions accept a leading batch shape ``(..., 3)`` and return matching
leading shapes.
"""

from __future__ import annotations

import math
from typing import Any, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    'rotation_matrix',
    'rpy_from_matrix',
    'euler_rate_matrix',
    'euler_rate_matrix_derivative',
    'euler_rates_to_angular_velocity',
    'angular_velocity_to_euler_rates',
    'euler_accels_to_angular_accel',
    'euler_derivatives_to_angular',
    'angular_accel_to_euler_accels',
    'carry_motion',
    'euler_rate_derivative_entries',
    'quaternion_from_rpy',
    'rpy_from_quaternion',
    'matrix_from_quaternion',
    'quaternion_from_matrix',
    'skew',
    'wrap_angle',
]


def wrap_angle(angle_rad: Any) -> Any:
    """Wrap an angle (float or array, rad) to ``[-pi, pi)``: ``(a + pi) mod 2 pi - pi``.

    Plain arithmetic on purpose: numpy arrays and floats take it as it is, and compiled
    kernels compile this same function (``numba.njit(wrap_angle)``), so there is one
    definition of the wrap (Python's float modulo equals numpy's for finite values).
    """
    return (angle_rad + np.pi) % (2.0 * np.pi) - np.pi


def rotation_matrix(rpy: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix platform -> world, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    rpy : array_like, shape (..., 3)
        Roll, pitch, yaw [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Notes
    -----
    Paper eq 17 (``R_{p,o}^T``).
    """
    rpy = np.asarray(rpy, dtype=float)
    ca, cb, cg = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sa, sb, sg = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    R = np.empty(rpy.shape[:-1] + (3, 3))
    R[..., 0, 0] = cg * cb
    R[..., 0, 1] = cg * sb * sa - sg * ca
    R[..., 0, 2] = cg * sb * ca + sg * sa
    R[..., 1, 0] = sg * cb
    R[..., 1, 1] = sg * sb * sa + cg * ca
    R[..., 1, 2] = sg * sb * ca - cg * sa
    R[..., 2, 0] = -sb
    R[..., 2, 1] = cb * sa
    R[..., 2, 2] = cb * ca
    return R


def rpy_from_matrix(R: ArrayLike) -> NDArray[np.float64]:
    """Roll, pitch, yaw [rad] of a rotation matrix (inverse of :func:`rotation_matrix`).

    Pitch is returned in [-pi/2, pi/2]; roll and yaw in (-pi, pi].
    """
    R = np.asarray(R, dtype=float)
    out = np.empty(R.shape[:-2] + (3,))
    out[..., 0] = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    out[..., 1] = np.arctan2(-R[..., 2, 0], np.hypot(R[..., 0, 0], R[..., 1, 0]))
    out[..., 2] = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return out


def skew(v: ArrayLike) -> NDArray[np.float64]:
    """Cross-product matrix ``[v]x`` with ``[v]x @ w = v x w``; shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


def euler_rate_matrix(rpy: ArrayLike) -> NDArray[np.float64]:
    """Matrix ``E`` with ``omega_world = E @ rpy_rates``; shape (..., 3, 3).

    Columns are the world directions of the roll, pitch and yaw axes:
    ``E = [Rz Ry e_x, Rz e_y, e_z]``. ``det E = cos(pitch)``.
    """
    rpy = np.asarray(rpy, dtype=float)
    E = np.zeros(rpy.shape[:-1] + (3, 3))
    E[..., 0, 0], E[..., 1, 0], E[..., 2, 0], E[..., 0, 1], E[..., 1, 1] = euler_rate_entries(
        rpy[..., 1], rpy[..., 2], np.cos, np.sin)
    E[..., 2, 2] = 1.0
    return E


def euler_rate_entries(pitch: Any, yaw: Any, cos: Any, sin: Any) -> Tuple[Any, Any, Any, Any, Any]:
    """Return the entries of :func:`euler_rate_matrix` that are not 0 or 1, one pose or arrays.

    ``(E[0, 0], E[1, 0], E[2, 0], E[0, 1], E[1, 1]) = (cos y cos p, sin y cos p, -sin p,
    -sin y, cos y)`` (``E[2, 2] = 1``). ``cos``, ``sin``: ``np.cos``, ``np.sin`` on arrays; the
    compiled forward kinematics passes ``math.cos``, ``math.sin`` (the one home of the map).
    """
    cb, cg = cos(pitch), cos(yaw)
    sb, sg = sin(pitch), sin(yaw)
    return cg * cb, sg * cb, -sb, -sg, cg


def euler_rates_kernel(pitch: Any, yaw: Any, w0: Any, w1: Any, w2: Any, cos: Any, sin: Any
                       ) -> Tuple[Any, Any, Any]:
    """Return the roll, pitch, yaw rates [rad/s] of a world angular velocity, one pose or arrays.

    The closed-form inverse of :func:`euler_rate_matrix` (singular at ``cos(pitch) = 0``);
    ``cos``, ``sin`` as :func:`euler_rate_entries` (the compiled plant step passes ``math``'s).
    """
    cb, sb, cg, sg = cos(pitch), sin(pitch), cos(yaw), sin(yaw)
    roll_rate = (cg * w0 + sg * w1) / cb
    return roll_rate, -sg * w0 + cg * w1, w2 + sb * roll_rate


def euler_rate_matrix_derivative(rpy: ArrayLike, rpy_rates: ArrayLike) -> NDArray[np.float64]:
    """Time derivative ``dE/dt`` of :func:`euler_rate_matrix`; shape (..., 3, 3)."""
    rpy = np.asarray(rpy, dtype=float)
    rates = np.asarray(rpy_rates, dtype=float)
    Ed = np.zeros(np.broadcast_shapes(rpy.shape, rates.shape)[:-1] + (3, 3))
    Ed[..., 0, 0], Ed[..., 1, 0], Ed[..., 2, 0], Ed[..., 0, 1], Ed[..., 1, 1] = (
        euler_rate_derivative_entries(rpy[..., 1], rpy[..., 2], rates[..., 1], rates[..., 2],
                                      np.cos, np.sin))
    return Ed


def euler_rate_derivative_entries(pitch: Any, yaw: Any, pitch_rate: Any, yaw_rate: Any,
                                  cos: Any, sin: Any) -> Tuple[Any, Any, Any, Any, Any]:
    """Return the entries of :func:`euler_rate_matrix_derivative` that are not 0 (pose or arrays).

    In the order of :func:`euler_rate_entries` (the time derivatives of those entries);
    ``cos``, ``sin`` as there.
    """
    cb, cg = cos(pitch), cos(yaw)
    sb, sg = sin(pitch), sin(yaw)
    db, dg = pitch_rate, yaw_rate
    return (-sg * dg * cb - cg * sb * db, cg * dg * cb - sg * sb * db, -cb * db, -cg * dg,
            -sg * dg)


def euler_rates_to_angular_velocity(rpy: ArrayLike, rpy_rates: ArrayLike) -> NDArray[np.float64]:
    """World angular velocity [rad/s] from roll-pitch-yaw rates [rad/s]; shape (..., 3)."""
    return np.einsum('...ij,...j->...i', euler_rate_matrix(rpy), np.asarray(rpy_rates, float))


def angular_velocity_to_euler_rates(rpy: ArrayLike, omega_world: ArrayLike) -> NDArray[np.float64]:
    """Roll-pitch-yaw rates [rad/s] from world angular velocity [rad/s]; shape (..., 3).

    Uses the closed-form inverse of ``E``; singular at ``cos(pitch) = 0``.
    """
    rpy = np.asarray(rpy, dtype=float)
    w = np.asarray(omega_world, dtype=float)
    out = np.empty(np.broadcast_shapes(rpy.shape, w.shape))
    out[..., 0], out[..., 1], out[..., 2] = euler_rates_kernel(
        rpy[..., 1], rpy[..., 2], w[..., 0], w[..., 1], w[..., 2], np.cos, np.sin)
    return out


def _angular_accel(E: NDArray[np.float64], rpy: ArrayLike, rates: NDArray[np.float64],
                   rpy_accels: ArrayLike) -> NDArray[np.float64]:
    """``E rpy'' + E' rpy'`` with ``E`` given (:func:`euler_rate_matrix` of ``rpy``)."""
    return (np.einsum('...ij,...j->...i', E, np.asarray(rpy_accels, float))
            + np.einsum('...ij,...j->...i', euler_rate_matrix_derivative(rpy, rates), rates))


def euler_accels_to_angular_accel(rpy: ArrayLike, rpy_rates: ArrayLike,
                                  rpy_accels: ArrayLike) -> NDArray[np.float64]:
    """World angular acceleration ``E rpy'' + E' rpy'`` [rad/s^2]; shape (..., 3)."""
    rates = np.asarray(rpy_rates, dtype=float)
    return _angular_accel(euler_rate_matrix(rpy), rpy, rates, rpy_accels)


def euler_derivatives_to_angular(rpy: ArrayLike, rpy_rates: ArrayLike, rpy_accels: ArrayLike
                                 ) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World angular velocity [rad/s] and acceleration [rad/s^2]; each shape (..., 3).

    :func:`euler_rates_to_angular_velocity` and :func:`euler_accels_to_angular_accel` in one
    call that builds ``E`` once (the same numbers bit for bit).
    """
    rates = np.asarray(rpy_rates, dtype=float)
    E = euler_rate_matrix(rpy)
    return (np.einsum('...ij,...j->...i', E, rates), _angular_accel(E, rpy, rates, rpy_accels))


def angular_accel_to_euler_accels(rpy: ArrayLike, rpy_rates: ArrayLike,
                                  omega_dot_world: ArrayLike) -> NDArray[np.float64]:
    """Roll-pitch-yaw accelerations [rad/s^2] from world angular acceleration."""
    rates = np.asarray(rpy_rates, dtype=float)
    rhs = np.asarray(omega_dot_world, float) - np.einsum(
        '...ij,...j->...i', euler_rate_matrix_derivative(rpy, rates), rates)
    return angular_velocity_to_euler_rates(rpy, rhs)


def quaternion_from_rpy(rpy: ArrayLike) -> NDArray[np.float64]:
    """Return the unit quaternion ``(x, y, z, w)`` of ``Rz(yaw) Ry(pitch) Rx(roll)``; (..., 4)."""
    rpy = np.asarray(rpy, dtype=float) * 0.5
    ca, cb, cg = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sa, sb, sg = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    q = np.empty(rpy.shape[:-1] + (4,))
    q[..., 0] = sa * cb * cg - ca * sb * sg
    q[..., 1] = ca * sb * cg + sa * cb * sg
    q[..., 2] = ca * cb * sg - sa * sb * cg
    q[..., 3] = ca * cb * cg + sa * sb * sg
    return q


def matrix_from_quaternion(quat_xyzw: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a quaternion ``(x, y, z, w)`` (normalised first); (..., 3, 3)."""
    q = np.asarray(quat_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def rpy_from_quaternion(quat_xyzw: ArrayLike) -> NDArray[np.float64]:
    """Roll, pitch, yaw [rad] of a quaternion ``(x, y, z, w)``; shape (..., 3)."""
    return rpy_from_matrix(matrix_from_quaternion(quat_xyzw))


def quaternion_from_matrix(R: ArrayLike) -> NDArray[np.float64]:
    """Return the unit quaternion ``(x, y, z, w)``, ``w >= 0``, of a rotation matrix; (..., 4).

    Shepperd's method: pick the largest of ``w, x, y, z`` to divide by, so it is
    accurate for every rotation.
    """
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    cand = np.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
                     1 - m00 - m11 + m22, 1 + m00 + m11 + m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    s = 2.0 * np.sqrt(np.take_along_axis(cand, k[..., None], axis=-1)[..., 0])
    d21 = R[..., 2, 1] - R[..., 1, 2]
    d02 = R[..., 0, 2] - R[..., 2, 0]
    d10 = R[..., 1, 0] - R[..., 0, 1]
    s01 = R[..., 0, 1] + R[..., 1, 0]
    s02 = R[..., 0, 2] + R[..., 2, 0]
    s12 = R[..., 1, 2] + R[..., 2, 1]
    qx = np.where(k == 0, s / 4, np.where(k == 1, s01 / s, np.where(k == 2, s02 / s, d21 / s)))
    qy = np.where(k == 0, s01 / s, np.where(k == 1, s / 4, np.where(k == 2, s12 / s, d02 / s)))
    qz = np.where(k == 0, s02 / s, np.where(k == 1, s12 / s, np.where(k == 2, s / 4, d10 / s)))
    qw = np.where(k == 0, d21 / s, np.where(k == 1, d02 / s, np.where(k == 2, d10 / s, s / 4)))
    q[..., 0], q[..., 1], q[..., 2], q[..., 3] = qx, qy, qz, qw
    sign = np.where(q[..., 3] < 0, -1.0, 1.0)
    return q * sign[..., None]


def carry_motion(pose: ArrayLike, twist: ArrayLike, accel: ArrayLike, dt_s: float
                 ) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Carry one motion sample ``dt_s`` on by its velocity and acceleration; (pose, twist).

    ``pose`` is ``(x, y, z, roll, pitch, yaw)`` [m, rad], ``twist`` ``(v, omega)`` and ``accel``
    ``(a, omega_dot)`` in the world frame [m/s, rad/s, m/s^2, rad/s^2], each (6,). A
    second-order Taylor step: the position by ``v dt + a dt^2 / 2``, the angles by their
    rates and accelerations (``rpy' = E^-1 omega``, ``rpy'' = E^-1 (omega_dot - E' rpy')``);
    the twist by ``accel dt``. The error is third order in ``dt_s`` (the jerk's), so a sample a
    control step old is carried to the step's time to ~1e-9 of the motion. Scalar arithmetic
    (one sample, on a controller's realtime path: a few microseconds).
    """
    x, y, z, _, pitch, yaw = (float(q) for q in np.asarray(pose, dtype=float).reshape(6))
    v = [float(q) for q in np.asarray(twist, dtype=float).reshape(6)]
    a = [float(q) for q in np.asarray(accel, dtype=float).reshape(6)]
    cos, sin = math.cos, math.sin
    rates = euler_rates_kernel(pitch, yaw, v[3], v[4], v[5], cos, sin)
    e00, e10, e20, e01, e11 = euler_rate_derivative_entries(pitch, yaw, rates[1], rates[2],
                                                            cos, sin)
    angle_accels = euler_rates_kernel(pitch, yaw, a[3] - (e00 * rates[0] + e01 * rates[1]),
                                      a[4] - (e10 * rates[0] + e11 * rates[1]),
                                      a[5] - e20 * rates[0], cos, sin)
    half = 0.5 * dt_s
    out = np.array(pose, dtype=float).reshape(6)
    out += dt_s * np.array([v[0] + half * a[0], v[1] + half * a[1], v[2] + half * a[2],
                            rates[0] + half * angle_accels[0], rates[1] + half * angle_accels[1],
                            rates[2] + half * angle_accels[2]])
    return out, np.array(v) + dt_s * np.array(a)
