"""Inverse kinematics of the legs (paper eqs 15-24) and what eqs 26-31 need.

Conventions
-----------
* ``pose`` (..., 6) = ``(x, y, z, roll, pitch, yaw)`` [m, rad]; ``z`` is heave
  from the neutral height, so ``p_world = (x, y, z_p0 + z)`` (eq 18).
* ``twist`` (..., 6) = ``(v_p, omega)``, world frame [m/s, rad/s].
* ``accel`` (..., 6) = ``(a_p, omega_dot)``, world frame [m/s^2, rad/s^2].
* Leg ``i`` (0..5; paper 1..6) runs from the spherical joint ``B_i`` (fixed in
  the world) to the universal joint ``T_i`` (fixed in the platform); actuated
  length ``l_a = |T_i - B_i|``, unit vector ``n_i = (T_i - B_i) / l_a``.
* Leg frame (columns): ``x_leg = y_leg x n``, ``y_leg = unit(n x u1)``,
  ``z_leg = n``, with ``u1`` the U-joint axis fixed in the platform. ``y_leg``
  is the U-joint axis fixed in the leg, so the leg's spin about ``n`` is the one
  the U-joint imposes.

Every input accepts shape (6,) or (..., 6); outputs keep the leading shape.
Velocity outputs are exactly linear in ``twist``; acceleration outputs are
affine in ``accel`` with velocity-product terms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidInputError, StrokeLimitError
from .geometry import Platform
from .rotations import (angular_accel_to_euler_accels, angular_velocity_to_euler_rates,
                        euler_accels_to_angular_accel, euler_rates_to_angular_velocity,
                        rotation_matrix)

__all__ = [
    'LegKinematics',
    'WorkspaceReport',
    'inverse_kinematics',
    'leg_lengths',
    'leg_jacobian',
    'jacobian_condition_number',
    'check_workspace',
    'require_in_workspace',
    'pose_rates_to_twist',
    'twist_to_pose_rates',
    'pose_accels_to_accel',
    'accel_to_pose_accels',
]

Array = NDArray[np.float64]


def _batch(x: ArrayLike, name: str, width: int = 6) -> Tuple[Array, Tuple[int, ...]]:
    """Flatten ``x`` (..., width) to (N, width), checking shape and finiteness."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != width:
        raise InvalidInputError(f'{name}: expected shape (..., {width}), got {a.shape}.')
    lead = a.shape[:-1]
    a = a.reshape(-1, width)
    finite = np.isfinite(a)
    if not finite.all():
        k, j = np.argwhere(~finite)[0]
        raise InvalidInputError(f'{name}: non-finite value {float(a[k, j])!r} at sample {int(k)}, '
                                f'component {int(j)}; all values must be finite.')
    return a, lead


def _cross(a: Array, b: Array) -> Array:
    """Cross product over the last axis with broadcasting (cheaper than np.cross)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    c0 = a1 * b2
    c0 -= a2 * b1
    c1 = a2 * b0
    c1 -= a0 * b2
    c2 = a0 * b1
    c2 -= a1 * b0
    out = np.empty(c0.shape + (3,))
    out[..., 0] = c0
    out[..., 1] = c1
    out[..., 2] = c2
    return out


def _dot(a: Array, b: Array) -> Array:
    return (a * b).sum(axis=-1)


def _cc(a: Array, b: Array) -> Array:
    """Cross product of component-first arrays (3, ...), with broadcasting."""
    c0 = a[1] * b[2]
    c0 -= a[2] * b[1]
    c1 = a[2] * b[0]
    c1 -= a[0] * b[2]
    c2 = a[0] * b[1]
    c2 -= a[1] * b[0]
    out = np.empty((3,) + c0.shape)
    out[0] = c0
    out[1] = c1
    out[2] = c2
    return out


def _cd(a: Array, b: Array) -> Array:
    """Dot product of component-first arrays (3, ...) -> (...)."""
    out = a[0] * b[0]
    out += a[1] * b[1]
    out += a[2] * b[2]
    return out


@dataclass(frozen=True, eq=False)
class LegKinematics:
    """Leg kinematics for a batch of poses; leading shape ``S`` as the input pose.

    Attributes
    ----------
    pose, twist, accel : ndarray, shape S + (6,)
        The inputs (zeros where not given).
    rotation : ndarray, S + (3, 3)
        ``R`` platform -> world (eq 17).
    platform_position_world : ndarray, S + (3,)
        ``x_p(o)`` (eq 18) [m].
    top_joints_world : ndarray, S + (6, 3)
        ``T_i`` in the world (eq 20) [m].
    top_joints_rel_world : ndarray, S + (6, 3)
        ``r_i = R T_i^p``, from p to ``T_i``, world axes [m].
    leg_vectors : ndarray, S + (6, 3)
        ``T_i - B_i`` [m].
    lengths_m : ndarray, S + (6,)
        Actuated lengths ``l_a`` (eq 24) [m].
    unit_vectors : ndarray, S + (6, 3)
        ``n_i`` (the paper's ``k_Bi``).
    top_joint_velocity_world, top_joint_accel_world : ndarray, S + (6, 3)
        ``v_T`` (eq 22) [m/s] and ``a_T = a_p + omega_dot x r + omega x (omega x r)``
        (corrected eq 23) [m/s^2].
    length_rates_m_s, length_accels_m_s2 : ndarray, S + (6,)
        ``l_a'`` [m/s], ``l_a''`` [m/s^2].
    unit_rates, unit_accels : ndarray, S + (6, 3)
        ``n'`` [1/s], ``n''`` [1/s^2].
    ujoint_axes_world : ndarray, S + (6, 3)
        ``u1 = R u1^p``, the U-joint axis fixed in the platform.
    leg_frames : ndarray, S + (6, 3, 3)
        Columns ``(x_leg, y_leg, n)`` in world coordinates (the paper's
        ``i_Bi, j_Bi, k_Bi``).
    leg_spin_rates_rad_s, leg_spin_accels_rad_s2 : ndarray, S + (6,)
        Spin ``omega_s = omega_leg . n`` imposed by the U-joint and its rate.
    leg_angular_velocity_world, leg_angular_accel_world : ndarray, S + (6, 3)
        ``omega_leg = n x n' + omega_s n`` [rad/s] and its derivative
        ``n x n'' + omega_s' n + omega_s n'`` [rad/s^2].
    leg_angular_velocity_leg, leg_angular_accel_leg : ndarray, S + (6, 3)
        The same in leg-frame components ``(x_leg, y_leg, n)``.
    """

    pose: Array
    twist: Array
    accel: Array
    rotation: Array
    platform_position_world: Array
    top_joints_world: Array
    top_joints_rel_world: Array
    leg_vectors: Array
    lengths_m: Array
    unit_vectors: Array
    top_joint_velocity_world: Array
    top_joint_accel_world: Array
    length_rates_m_s: Array
    length_accels_m_s2: Array
    unit_rates: Array
    unit_accels: Array
    ujoint_axes_world: Array
    leg_frames: Array
    leg_spin_rates_rad_s: Array
    leg_spin_accels_rad_s2: Array
    leg_angular_velocity_world: Array
    leg_angular_accel_world: Array
    leg_angular_velocity_leg: Array
    leg_angular_accel_leg: Array


def _pose_core(platform: Platform, pose: Array) -> Tuple[Array, Array, Array, Array]:
    """R, p_world, r_i and T_i for a flat (N, 6) pose batch."""
    R = rotation_matrix(pose[:, 3:])
    p = pose[:, :3].copy()
    p[:, 2] += platform.neutral_height_m
    r = np.matmul(platform.top_joints_platform, R.transpose(0, 2, 1))  # (N,6,3) = R T^p
    T = r + p[:, None, :]
    return R, p, r, T


def inverse_kinematics(platform: Platform, pose: ArrayLike, twist: Optional[ArrayLike] = None,
                       accel: Optional[ArrayLike] = None) -> LegKinematics:
    """Leg lengths, rates, accelerations and leg angular motion for platform motion.

    Parameters
    ----------
    platform : Platform
    pose : array_like, shape (6,) or (..., 6)
        ``(x, y, z, roll, pitch, yaw)`` [m, rad], ``z`` heave from ``z_p0``.
    twist : array_like, shape matching ``pose``, optional
        ``(v_p, omega)`` world frame [m/s, rad/s]; zero if omitted.
    accel : array_like, shape matching ``pose``, optional
        ``(a_p, omega_dot)`` world frame [m/s^2, rad/s^2]; zero if omitted.

    Returns
    -------
    LegKinematics

    Raises
    ------
    InvalidInputError
        Bad shape or non-finite value in ``pose``, ``twist`` or ``accel``.

    Notes
    -----
    Eqs 18, 20, 22 and 24; eq 23 corrected to
    ``a_T = a_p + omega_dot x r + omega x (omega x r)`` (the paper's
    ``2 omega x v_T(p)`` is a Coriolis term that does not belong to a point fixed
    in the body). With ``d = T - B``, ``l = |d|``, ``n = d / l``:

    .. math::
        \\dot l = n \\cdot v_T, \\quad
        \\dot n = (v_T - \\dot l n) / l, \\quad
        \\ddot l = n \\cdot a_T + (|v_T|^2 - \\dot l^2) / l, \\quad
        \\ddot n = (a_T - \\ddot l n - 2 \\dot l \\dot n) / l.

    Leg spin from the U-joint (``s = n x u1``, ``y = s/|s|``, ``m = u1 x y``):
    the leg turns relative to the platform only about ``u1`` and ``y``, so
    ``(omega_leg - omega_p) . m = 0``, hence
    ``omega_s = (omega_p - n x n') . m / |s|``; equivalently
    ``omega_s = y' . (n x y)`` from differentiating the leg frame (the tests
    check both). ``omega_s'`` follows from differentiating the constraint.
    """
    P, lead = _batch(pose, 'pose')
    N = P.shape[0]
    if twist is None:
        V = np.zeros_like(P)
    else:
        V, _ = _batch(twist, 'twist')
        if V.shape[0] != N:
            raise InvalidInputError(f'twist: expected {N} samples like pose, got {V.shape[0]}.')
    if accel is None:
        A = np.zeros_like(P)
    else:
        A, _ = _batch(accel, 'accel')
        if A.shape[0] != N:
            raise InvalidInputError(f'accel: expected {N} samples like pose, got {A.shape[0]}.')

    # Internally component-first (3, N, 6): contiguous per component, so the many
    # small vector operations stay cheap for one sample and fast for big batches.
    R = rotation_matrix(P[:, 3:])
    p = P[:, :3].copy()
    p[:, 2] += platform.neutral_height_m
    r = np.matmul(R, platform.top_joints_platform.T).transpose(1, 0, 2)       # (3,N,6)
    T = r + p.T[:, :, None]
    d = T - platform.base_joints_world.T[:, None, :]
    l = np.sqrt(_cd(d, d))
    inv_l = 1.0 / l
    n = d * inv_l

    v = V[:, :3].T[:, :, None]
    w = V[:, 3:].T[:, :, None]
    a = A[:, :3].T[:, :, None]
    wd = A[:, 3:].T[:, :, None]

    wxr = _cc(w, r)
    vT = v + wxr
    ldot = _cd(n, vT)
    ndot = (vT - ldot * n) * inv_l
    aT = a + _cc(wd, r) + _cc(w, wxr)
    lddot = _cd(n, aT) + (_cd(vT, vT) - ldot * ldot) * inv_l
    nddot = (aT - lddot * n - 2.0 * ldot * ndot) * inv_l

    # U-joint: u1 fixed in the platform; the second axis, fixed in the leg, is
    # perpendicular to both u1 and n, so it is y = unit(s), s = n x u1.
    u1 = np.matmul(R, platform.ujoint_axes_platform.T).transpose(1, 0, 2)
    s = _cc(n, u1)
    inv_sig = 1.0 / np.sqrt(_cd(s, s))
    y = s * inv_sig
    # The leg may rotate relative to the platform only about u1 and y, so
    # (omega_leg - omega_p) . m = 0 with m = u1 x y, and n . m = |s|. Solving for
    # the spin omega_s in omega_leg = n x n' + omega_s n gives the closed form below;
    # differentiating the constraint once more gives omega_s'.
    m = _cc(u1, y)
    w_perp = _cc(n, ndot)
    spin = _cd(w - w_perp, m) * inv_sig
    w_leg = w_perp + spin * n
    # m' = u1' x y + u1 x y', with u1' = omega_p x u1 and y' = omega_leg x y.
    m_dot = _cc(_cc(w, u1), y) + _cc(u1, _cc(w_leg, y))
    a_perp = _cc(n, nddot)
    spin_d = (_cd(wd - a_perp - spin * ndot, m) - _cd(w_leg - w, m_dot)) * inv_sig
    a_leg = a_perp + spin_d * n + spin * ndot
    x = _cc(y, n)

    def vec(arr: Array) -> Array:
        """(3, N, 6) -> lead + (6, 3)."""
        return arr.transpose(1, 2, 0).reshape(lead + (6, 3))

    frames = np.stack([x, y, n], axis=-1)             # (3,N,6,3): [row, n, leg, column]
    frames = frames.transpose(1, 2, 0, 3).reshape(lead + (6, 3, 3))
    w_leg_l = np.stack([_cd(x, w_leg), _cd(y, w_leg), spin], axis=-1)
    a_leg_l = np.stack([_cd(x, a_leg), _cd(y, a_leg), _cd(n, a_leg)], axis=-1)

    def sh(arr: Array) -> Array:
        return arr.reshape(lead + arr.shape[1:])

    return LegKinematics(
        pose=sh(P), twist=sh(V), accel=sh(A), rotation=sh(R), platform_position_world=sh(p),
        top_joints_world=vec(T), top_joints_rel_world=vec(r), leg_vectors=vec(d),
        lengths_m=sh(l), unit_vectors=vec(n), top_joint_velocity_world=vec(vT),
        top_joint_accel_world=vec(aT), length_rates_m_s=sh(ldot),
        length_accels_m_s2=sh(lddot), unit_rates=vec(ndot), unit_accels=vec(nddot),
        ujoint_axes_world=vec(u1), leg_frames=frames, leg_spin_rates_rad_s=sh(spin),
        leg_spin_accels_rad_s2=sh(spin_d), leg_angular_velocity_world=vec(w_leg),
        leg_angular_accel_world=vec(a_leg), leg_angular_velocity_leg=sh(w_leg_l),
        leg_angular_accel_leg=sh(a_leg_l))


def leg_lengths(platform: Platform, pose: ArrayLike) -> Array:
    """Actuated leg lengths ``l_a`` [m] only (eq 24); shape ``pose.shape[:-1] + (6,)``.

    The cheap path for callers that need no rates (e.g. a 1 kHz controller).
    """
    P, lead = _batch(pose, 'pose')
    _, _, _, T = _pose_core(platform, P)
    d = T - platform.base_joints_world
    return np.sqrt(_dot(d, d)).reshape(lead + (6,))


def _jacobian_flat(platform: Platform, P: Array) -> Tuple[Array, Array]:
    _, _, r, T = _pose_core(platform, P)
    d = T - platform.base_joints_world
    l = np.sqrt(_dot(d, d))
    n = d / l[..., None]
    J = np.concatenate([n, _cross(r, n)], axis=-1)
    return J, l


def leg_jacobian(platform: Platform, pose: ArrayLike) -> Array:
    """Leg Jacobian ``J`` with ``l_a' = J @ twist_world``; shape ``S + (6, 6)``.

    Notes
    -----
    Row ``i`` is ``[n_i, r_i x n_i]`` (from eq 22: ``l' = n . (v + omega x r)``).
    """
    P, lead = _batch(pose, 'pose')
    J, _ = _jacobian_flat(platform, P)
    return J.reshape(lead + (6, 6))


def jacobian_condition_number(platform: Platform, pose: ArrayLike) -> Array:
    """2-norm condition number of :func:`leg_jacobian`; shape ``S``.

    Mixed units (m and m/rad) make it depend on the length scale; it is used
    here as a relative measure of closeness to a singularity.
    """
    P, lead = _batch(pose, 'pose')
    J, _ = _jacobian_flat(platform, P)
    return np.linalg.cond(J).reshape(lead)


@dataclass(frozen=True, eq=False)
class WorkspaceReport:
    """Stroke check of a batch of poses; leading shape ``S`` as the input.

    Attributes
    ----------
    lengths_m : ndarray, S + (6,)
        Actuated lengths [m].
    lower_limit_m, upper_limit_m : float
        Limits used, margin included [m].
    below_min, above_max : ndarray of bool, S + (6,)
        Per-leg violations.
    margin_m : ndarray, S + (6,)
        Distance to the nearer (raw) stroke limit, negative outside [m].
    in_workspace : ndarray of bool, S
        All six legs within limits.
    all_in_workspace : bool
    first_violation : tuple (sample, leg) or None
        Flat sample index and leg of the first violation.
    min_margin_m : float
        Smallest ``margin_m`` over the batch [m].
    """

    lengths_m: Array
    lower_limit_m: float
    upper_limit_m: float
    below_min: NDArray[np.bool_]
    above_max: NDArray[np.bool_]
    margin_m: Array
    in_workspace: NDArray[np.bool_]
    all_in_workspace: bool
    first_violation: Optional[Tuple[int, int]]
    min_margin_m: float


def check_workspace(platform: Platform, pose: ArrayLike, margin_m: float = 0.0) -> WorkspaceReport:
    """Check that every leg of every pose stays inside the stroke, less ``margin_m``.

    Parameters
    ----------
    platform : Platform
    pose : array_like, (6,) or (..., 6)
    margin_m : float
        Required clearance from each stroke limit [m], >= 0.

    Returns
    -------
    WorkspaceReport
    """
    if not (np.isfinite(margin_m) and margin_m >= 0.0):
        raise InvalidInputError(f'margin_m: must be finite and >= 0, got {margin_m!r}.')
    P, lead = _batch(pose, 'pose')
    _, _, _, T = _pose_core(platform, P)
    d = T - platform.base_joints_world
    l = np.sqrt(_dot(d, d))
    lo = platform.min_length_m + margin_m
    hi = platform.max_length_m - margin_m
    below, above = l < lo, l > hi
    bad = below | above
    ok = ~bad.any(axis=-1)
    margin = np.minimum(l - platform.min_length_m, platform.max_length_m - l)
    first = None
    if not ok.all():
        k, j = np.argwhere(bad)[0]
        first = (int(k), int(j))
    return WorkspaceReport(
        lengths_m=l.reshape(lead + (6,)), lower_limit_m=lo, upper_limit_m=hi,
        below_min=below.reshape(lead + (6,)), above_max=above.reshape(lead + (6,)),
        margin_m=margin.reshape(lead + (6,)), in_workspace=ok.reshape(lead),
        all_in_workspace=bool(ok.all()), first_violation=first,
        min_margin_m=float(margin.min()))


def require_in_workspace(platform: Platform, pose: ArrayLike,
                         margin_m: float = 0.0) -> WorkspaceReport:
    """Like :func:`check_workspace` but raise on the first violation.

    Raises
    ------
    StrokeLimitError
        Names the sample index, the leg, its length and the allowed range.
    InvalidInputError
        Non-finite pose.
    """
    rep = check_workspace(platform, pose, margin_m)
    if rep.first_violation is not None:
        k, j = rep.first_violation
        length = rep.lengths_m.reshape(-1, 6)[k, j]
        raise StrokeLimitError(
            f'pose sample {k}, leg {j}: actuated length {length:.6g} m outside the allowed '
            f'range [{rep.lower_limit_m:.6g}, {rep.upper_limit_m:.6g}] m '
            f'(stroke [{platform.min_length_m:.6g}, {platform.max_length_m:.6g}] m, '
            f'margin {margin_m:.6g} m).')
    return rep


def pose_rates_to_twist(pose: ArrayLike, pose_rates: ArrayLike) -> Array:
    """World twist ``(v_p, omega)`` from pose derivatives ``(x', y', z', rpy')``."""
    pose = np.asarray(pose, dtype=float)
    rates = np.asarray(pose_rates, dtype=float)
    out = np.empty(np.broadcast_shapes(pose.shape, rates.shape))
    out[..., :3] = rates[..., :3]
    out[..., 3:] = euler_rates_to_angular_velocity(pose[..., 3:], rates[..., 3:])
    return out


def twist_to_pose_rates(pose: ArrayLike, twist: ArrayLike) -> Array:
    """Pose derivatives from a world twist (singular at pitch = +-90 deg)."""
    pose = np.asarray(pose, dtype=float)
    twist = np.asarray(twist, dtype=float)
    out = np.empty(np.broadcast_shapes(pose.shape, twist.shape))
    out[..., :3] = twist[..., :3]
    out[..., 3:] = angular_velocity_to_euler_rates(pose[..., 3:], twist[..., 3:])
    return out


def pose_accels_to_accel(pose: ArrayLike, pose_rates: ArrayLike, pose_accels: ArrayLike) -> Array:
    """World acceleration ``(a_p, omega_dot)`` from pose first and second derivatives."""
    pose = np.asarray(pose, dtype=float)
    rates = np.asarray(pose_rates, dtype=float)
    acc = np.asarray(pose_accels, dtype=float)
    out = np.empty(np.broadcast_shapes(pose.shape, rates.shape, acc.shape))
    out[..., :3] = acc[..., :3]
    out[..., 3:] = euler_accels_to_angular_accel(pose[..., 3:], rates[..., 3:], acc[..., 3:])
    return out


def accel_to_pose_accels(pose: ArrayLike, pose_rates: ArrayLike, accel: ArrayLike) -> Array:
    """Pose second derivatives from the world acceleration and pose rates."""
    pose = np.asarray(pose, dtype=float)
    rates = np.asarray(pose_rates, dtype=float)
    acc = np.asarray(accel, dtype=float)
    out = np.empty(np.broadcast_shapes(pose.shape, rates.shape, acc.shape))
    out[..., :3] = acc[..., :3]
    out[..., 3:] = angular_accel_to_euler_accels(pose[..., 3:], rates[..., 3:], acc[..., 3:])
    return out
