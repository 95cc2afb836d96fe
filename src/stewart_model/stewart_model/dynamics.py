"""Inverse dynamics of the 6-SBU platform: three models behind one interface.

``inverse_dynamics(platform, pose, twist, accel, model)`` returns the six axial
actuator forces ``F`` [N] (force the screw applies to the nut along
``n_i = (T_i - B_i)/l_i``; positive extends the leg) and a breakdown.

Models
------
``rigid``
    Platform only: ``J^T F = W``, with ``W`` the platform's inertial + gravity
    wrench about ``p`` (:func:`platform_wrench`). The paper's CoM-at-``p`` is
    generalised to a CoM offset ``c`` (zero offset reproduces it).
``enhanced``
    The paper's eqs 25-31 (Newton-Euler shortcut): slender-rod lower leg
    pivoting at ``B_i`` and supported laterally at the nut (lever arm
    ``l_a - l^u``), point-mass upper leg at ``l_a - l^u/2``, spherical- and
    universal-joint friction about ``y_leg`` with a regularised sign. Linear in
    ``F``: the 6x6 system of eqs 28 + 30 is assembled and solved; the sign of
    each joint's normal load is fixed by a short re-solve. Interpretations of
    the printed equations are listed in docs/MODEL-dynamics.md (D-E1..D-E9).
``exact``
    Multibody inverse dynamics by Kane's method with the platform twist as
    generalised speeds: platform + per leg a lower body (rotating about
    ``B_i``) and an upper body (sliding along the leg with the same angular
    velocity), general CoM distances and axisymmetric inertias, the leg spin
    imposed by the U-joint, Coulomb friction torques at both joints whose
    magnitudes ``c |reaction|`` come from a per-leg Newton-Euler solve, iterated
    to a fixed point.

Conventions
-----------
World frame, z up, gravity ``-g e_z``. Twist ``(v_p, omega)`` and accel
``(a_p, omega_dot)`` in world axes, ``p`` the platform reference point. A
generalised force ``Q`` (6,) is conjugate to the twist: its power is
``Q . twist``; a force ``f`` applied at a point with partial velocity ``J_v``
contributes ``J_v^T f``. Wrenches are ``(force, moment about p)``.

Actuator (rotor + screw) inertia and screw friction are not part of any model
here; :mod:`stewart_model.actuator` adds them identically for all three.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConvergenceError, InvalidInputError, SingularConfigurationError
from .geometry import Platform
from .kinematics import LegKinematics, inverse_kinematics

__all__ = [
    'MODELS',
    'ForceBreakdown',
    'ExactTerms',
    'inverse_dynamics',
    'platform_wrench',
    'exact_terms',
    'exact_generalised_inertia_force',
    'exact_joint_reactions',
    'exact_friction_generalised_force',
    'mechanical_energy',
    'regularised_sign',
    'regularised_direction',
]

Array = NDArray[np.float64]

MODELS: Tuple[str, ...] = ('rigid', 'enhanced', 'exact')
"""Valid values of ``model`` in :func:`inverse_dynamics`."""

#: Fixed-point tolerance of the exact model's friction loop, relative to max |F|.
FRICTION_RTOL = 1e-10
#: Absolute floor of that tolerance [N].
FRICTION_ATOL_N = 1e-9
#: Iteration cap of the friction loop (it contracts by ~c/l ~ 1e-3 per pass).
FRICTION_MAX_ITERATIONS = 50

_EZ = np.array([0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------- helpers

def _cross(a: Array, b: Array) -> Array:
    """Cross product over the last axis with broadcasting (cheaper than np.cross)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _dot(a: Array, b: Array) -> Array:
    return np.einsum('...i,...i->...', a, b)


def _flat6(x: Optional[ArrayLike], name: str, n: Optional[int]) -> Tuple[Array, Tuple[int, ...]]:
    """(..., 6) -> (N, 6) with shape and finiteness checks."""
    if x is None:
        if n is None:
            raise InvalidInputError(f'{name}: required.')
        return np.zeros((n, 6)), ()
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 6:
        raise InvalidInputError(f'{name}: expected shape (..., 6), got {a.shape}.')
    lead = a.shape[:-1]
    a = a.reshape(-1, 6)
    if not np.all(np.isfinite(a)):
        k, j = np.argwhere(~np.isfinite(a))[0]
        raise InvalidInputError(f'{name}: non-finite value {a[k, j]!r} at sample {int(k)}, '
                                f'component {int(j)}; all values must be finite.')
    if n is not None and a.shape[0] != n:
        raise InvalidInputError(f'{name}: expected {n} samples like pose, got {a.shape[0]}.')
    return a, lead


def regularised_sign(x: ArrayLike, scale: float) -> Array:
    """Smooth sign ``tanh(x / scale)`` replacing ``sgn`` in Coulomb friction laws."""
    return np.tanh(np.asarray(x, dtype=float) / scale)


def regularised_direction(v: ArrayLike, scale: float) -> Array:
    """Smooth unit direction ``v/|v| tanh(|v|/scale)`` (-> ``v/scale`` as ``v -> 0``)."""
    v = np.asarray(v, dtype=float)
    mag = np.sqrt(_dot(v, v))
    safe = np.where(mag > 1e-300, mag, 1.0)
    gain = np.where(mag > 1e-12 * scale, np.tanh(mag / scale) / safe, 1.0 / scale)
    return v * gain[..., None]


def _solve(A: Array, b: Array, what: str) -> Array:
    """Batched ``A x = b`` (A (..., 6, 6), b (..., 6)) naming the failure."""
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        raise SingularConfigurationError(
            f'{what}: the 6x6 system is singular at this configuration.') from None


def _axisym_apply(n: Array, transverse: float, axial: float, x: Array) -> Array:
    """``I x`` for an axisymmetric inertia about axis ``n``: ``I_t x + (I_a - I_t)(n.x) n``."""
    return transverse * x + (axial - transverse) * _dot(n, x)[..., None] * n


# --------------------------------------------------------------------- platform wrench

def _platform_wrench(platform: Platform, rotation: Array, twist: Array, accel: Array,
                     gravity_m_s2: float) -> Array:
    """Inertial + gravity wrench ``(f, m_p)`` of the top assembly about ``p``, world.

    Broadcasts ``rotation`` (..., 3, 3) with ``twist``/``accel`` (..., 6).
    """
    m = platform.mass_kg
    c = np.einsum('...ij,j->...i', rotation, platform.com_platform)
    w = twist[..., 3:]
    wd = accel[..., 3:]
    a_c = accel[..., :3] + _cross(wd, c) + _cross(w, _cross(w, c))
    f = m * a_c
    f[..., 2] += m * gravity_m_s2
    i_c = np.einsum('...ij,jk,...lk->...il', rotation, platform.inertia_com_platform, rotation)
    torque = (np.einsum('...ij,...j->...i', i_c, wd)
              + _cross(w, np.einsum('...ij,...j->...i', i_c, w)) + _cross(c, f))
    return np.concatenate([f, torque], axis=-1)


def platform_wrench(platform: Platform, pose: ArrayLike, twist: ArrayLike,
                    accel: ArrayLike) -> Array:
    """Wrench the legs must apply to the top assembly for the given motion.

    Parameters
    ----------
    platform : Platform
    pose, twist, accel : array_like, shape (6,) or (N, 6)
        Pose ``(x, y, z, roll, pitch, yaw)``; world twist and acceleration of ``p``.

    Returns
    -------
    ndarray, shape (..., 6)
        ``(f, m_p)``: force [N] and moment about ``p`` [N m], world axes.

    Notes
    -----
    Right-hand sides of eqs 28 and 30, generalised to a CoM offset ``c = R c^p``:

    .. math::
        f = m (a_c + g e_z), \\quad
        a_c = a_p + \\dot\\omega \\times c + \\omega \\times (\\omega \\times c),\\\\
        m_p = I_c \\dot\\omega + \\omega \\times I_c \\omega + c \\times f,
        \\quad I_c = R I_c^p R^T.

    With ``c = 0`` this is the paper's ``m^p (a_p + g k)`` and
    ``I alpha + P`` (eq 31, with the full tensor instead of its diagonal).
    """
    P, lead = _flat6(pose, 'pose', None)
    V, _ = _flat6(twist, 'twist', P.shape[0])
    A, _ = _flat6(accel, 'accel', P.shape[0])
    kin = inverse_kinematics(platform, P)
    W = _platform_wrench(platform, kin.rotation, V, A, platform.gravity_m_s2)
    return W.reshape(lead + (6,))


# ---------------------------------------------------------------------------- results

@dataclass(frozen=True, eq=False)
class ForceBreakdown:
    """Axial leg forces and their parts; leading shape ``S`` as the input pose.

    Attributes
    ----------
    model : str
        ``'rigid'``, ``'enhanced'`` or ``'exact'``.
    axial_force_n : ndarray, S + (6,)
        Actuator force along each leg [N] (screw on nut, positive extends the
        leg); conjugate to the actuated length in virtual work.
    platform_n : ndarray, S + (6,)
        Part carrying the top assembly's inertia and weight, ``J^{-T} W`` [N].
    legs_n : ndarray, S + (6,)
        Part due to the leg bodies' inertia and weight [N] (0 for ``rigid``).
    friction_n : ndarray, S + (6,)
        Part due to joint friction [N] (0 for ``rigid``);
        ``axial_force_n = platform_n + legs_n + friction_n``.
    top_joint_axial_force_n : ndarray, S + (6,)
        Force the leg applies to the platform at ``T_i`` along ``n_i`` [N]
        (``F - m^u (a_u + g e_z) . n``); equals ``axial_force_n`` for ``rigid``.
    top_joint_force_on_platform_n : ndarray S + (6, 3) or None
        Full force of each leg on the platform at ``T_i``, world [N] (``exact``).
    base_joint_force_on_leg_n : ndarray S + (6, 3) or None
        Force of the base on each leg at ``B_i``, world [N] (``exact``).
    friction_iterations : int
        Passes of the friction fixed point (``exact``: until the change in ``F``
        is below ``FRICTION_RTOL max|F| + FRICTION_ATOL_N``; ``enhanced``:
        re-solves until the normal-load signs are stable; ``rigid``: 0).
    """

    model: str
    axial_force_n: Array
    platform_n: Array
    legs_n: Array
    friction_n: Array
    top_joint_axial_force_n: Array
    top_joint_force_on_platform_n: Optional[Array]
    base_joint_force_on_leg_n: Optional[Array]
    friction_iterations: int


# ------------------------------------------------------------------------------ rigid

def _rigid(platform: Platform, kin: LegKinematics, W: Array) -> Array:
    n = kin.unit_vectors
    jac = np.concatenate([n, _cross(kin.top_joints_rel_world, n)], axis=-1)  # (N,6,6)
    return _solve(np.swapaxes(jac, -1, -2), W, 'rigid inverse dynamics (J^T F = W)')


# --------------------------------------------------------------------------- enhanced

def _enhanced(platform: Platform, kin: LegKinematics, W: Array,
              friction: bool = True, legs: bool = True) -> Tuple[Array, Array, int]:
    """Paper eqs 25-31, physically interpreted; returns (F, N_T, passes)."""
    g = platform.gravity_m_s2
    lo, up = platform.lower_leg, platform.upper_leg
    m_l = lo.mass_kg if legs else 0.0
    m_u = up.mass_kg if legs else 0.0
    jf = platform.joint_friction
    c_s = jf.spherical_m if friction else 0.0
    c_u = jf.universal_m if friction else 0.0
    w_reg = jf.regularisation_velocity_rad_s

    n = kin.unit_vectors
    r = kin.top_joints_rel_world
    l = kin.lengths_m
    w_leg = kin.leg_angular_velocity_world
    a_leg = kin.leg_angular_accel_world
    w_p = kin.twist[:, None, 3:]
    gz = g * _EZ

    # Lower leg = uniform slender rod of length l^l hinged at B (eq 26): moment
    # about B of its weight and inertia, with I_B = m l^2/3 transverse, 0 axial.
    k_rod = m_l * lo.length_m ** 2 / 3.0
    h_lower = (m_l * lo.length_m / 2.0 * _cross(n, np.broadcast_to(gz, n.shape))
               + _axisym_apply(n, k_rod, 0.0, a_leg)
               + _cross(w_leg, _axisym_apply(n, k_rod, 0.0, w_leg)))
    lever_m = l - up.length_m                       # B to the nut (eqs 26, 27)
    # Axial load the lower leg adds at B: weight component and centripetal
    # acceleration of its CoM (eq 26's {g k_z + omega^2 l/2}, sign corrected).
    ndot2 = _dot(kin.unit_rates, kin.unit_rates)
    lower_axial_n = m_l * (g * n[..., 2] - ndot2 * lo.length_m / 2.0)
    # Upper leg = point mass at l_a - l^u/2 from B (eq 29), full acceleration.
    a_u = kin.top_joint_accel_world - up.length_m / 2.0 * kin.unit_accels
    b_u = m_u * (a_u + gz)
    b_u_axial = _dot(b_u, n)

    # Friction directions (eqs 26, 27, 30 generalised from the scalar component
    # about j_Bi to the vector law, D-E5): spherical opposes w_leg, U-joint opposes
    # the leg's rotation relative to the platform.
    dir_s = regularised_direction(w_leg, w_reg)
    dir_u = regularised_direction(w_leg - w_p, w_reg)
    # A friction torque -c N dir_s at B is carried by a transverse force at the
    # nut: its contribution to the force passed on is -c N (dir_s x n) / lever.
    e_s = _cross(dir_s, n) / lever_m[..., None]

    # Transverse force passed to the platform: minus the support the nut gives the
    # lower leg, f_s = (H_B - tau_S) x n / lever (eqs 25-27).
    f_t0 = -_cross(h_lower, n) / lever_m[..., None]

    def solve(s_b: Array, s_t: Array) -> Array:
        t_f = -(c_s * s_b)[..., None] * e_s                        # F coefficient (force)
        t_m = (c_u * s_t)[..., None] * dir_u                       # F coefficient (torque)
        col_f = n + t_f
        col_m = _cross(r, col_f) + t_m
        A = np.concatenate([col_f, col_m], axis=-1)                # (N,6 legs,6)
        f0 = f_t0 + lower_axial_n[..., None] * t_f - b_u
        m0 = _cross(r, f0) - b_u_axial[..., None] * t_m
        rhs = W - np.concatenate([f0.sum(axis=-2), m0.sum(axis=-2)], axis=-1)
        return _solve(np.swapaxes(A, -1, -2), rhs, 'enhanced inverse dynamics (eqs 28, 30)')

    s_b = np.ones_like(l)
    s_t = np.ones_like(l)
    F = solve(s_b, s_t)
    passes = 1
    if c_s > 0.0 or c_u > 0.0:
        # Friction magnitude is c |normal load|; the paper's linear form c F holds
        # while the load is compressive. Re-solve with the sign pattern found.
        for _ in range(6):
            nb = np.where(F + lower_axial_n >= 0.0, 1.0, -1.0)
            nt = np.where(F - b_u_axial >= 0.0, 1.0, -1.0)
            if np.array_equal(nb, s_b) and np.array_equal(nt, s_t):
                break
            s_b, s_t = nb, nt
            F = solve(s_b, s_t)
            passes += 1
    return F, F - b_u_axial, passes


# ------------------------------------------------------------------------------ exact

@dataclass(frozen=True, eq=False)
class ExactTerms:
    """Configuration- and velocity-dependent terms of the exact model (flat batch N).

    Built by :func:`exact_terms` from one kinematics evaluation at zero platform
    acceleration plus the partial velocities (kinematics at the six unit twists).

    Attributes
    ----------
    kin : LegKinematics
        Kinematics at (pose, twist) with zero platform acceleration, shape (N, ...).
    leg_jacobian : ndarray (N, 6, 6)
        ``J_l``, ``l' = J_l u``.
    jv_lower, jv_upper, jw_leg : ndarray (N, 6, 3, 6)
        Partial velocities (per leg: 3 x 6) of the lower and upper body CoM and
        of the leg angular velocity.
    a_lower0, a_upper0, alpha0 : ndarray (N, 6, 3)
        Body accelerations at zero platform acceleration (velocity-product terms).
    lddot0 : ndarray (N, 6)
        Leg length acceleration at zero platform acceleration [m/s^2].
    """

    kin: LegKinematics
    leg_jacobian: Array
    jv_lower: Array
    jv_upper: Array
    jw_leg: Array
    a_lower0: Array
    a_upper0: Array
    alpha0: Array
    lddot0: Array


def exact_terms(platform: Platform, pose: Array, twist: Array) -> ExactTerms:
    """Kinematic terms of the exact model for flat (N, 6) pose and twist.

    Parameters
    ----------
    platform : Platform
    pose, twist : ndarray, shape (N, 6)

    Returns
    -------
    ExactTerms

    Notes
    -----
    Partial velocities come from the kinematics evaluated at the six unit
    twists (velocity kinematics are exactly linear in the twist), so no
    velocity equation is re-derived here. Body CoM velocities:
    lower ``v = d_l n'``, upper ``v = v_T - d_u n'`` (CoM at ``d_u`` below ``T``).
    """
    N = pose.shape[0]
    d_l = platform.lower_leg.com_from_base_joint_m
    d_u = platform.upper_leg.com_from_top_joint_m
    eye = np.eye(6)
    poses = np.concatenate([pose, np.repeat(pose, 6, axis=0)], axis=0)
    twists = np.concatenate([twist, np.tile(eye, (N, 1))], axis=0)
    k_all = inverse_kinematics(platform, poses, twists)

    def head(arr: Array) -> Array:
        return arr[:N]

    def partial(arr: Array) -> Array:
        # (N*6 twists, 6 legs, 3) -> (N, 6 legs, 3, 6 twists)
        return arr[N:].reshape((N, 6) + arr.shape[1:]).transpose(0, 2, 3, 1)

    kin = LegKinematics(**{f: head(getattr(k_all, f)) for f in LegKinematics.__dataclass_fields__})
    ndot_u = partial(k_all.unit_rates)
    jv_t = partial(k_all.top_joint_velocity_world)
    jw = partial(k_all.leg_angular_velocity_world)
    jl = k_all.length_rates_m_s[N:].reshape(N, 6, 6).transpose(0, 2, 1)
    return ExactTerms(
        kin=kin, leg_jacobian=jl, jv_lower=d_l * ndot_u, jv_upper=jv_t - d_u * ndot_u,
        jw_leg=jw, a_lower0=d_l * kin.unit_accels,
        a_upper0=kin.top_joint_accel_world - d_u * kin.unit_accels,
        alpha0=kin.leg_angular_accel_world, lddot0=kin.length_accels_m_s2)


def _body_accels(terms: ExactTerms, accel: Array) -> Tuple[Array, Array, Array]:
    """Lower/upper CoM and leg angular accelerations for accel (N, K, 6) -> (N, K, 6, 3)."""
    def lin(jac: Array, base: Array) -> Array:
        return base[:, None] + np.einsum('nlik,nqk->nqli', jac, accel)
    return (lin(terms.jv_lower, terms.a_lower0), lin(terms.jv_upper, terms.a_upper0),
            lin(terms.jw_leg, terms.alpha0))


def _leg_inertia_torques(platform: Platform, n: Array, w: Array,
                         alpha: Array) -> Tuple[Array, Array]:
    """``I alpha + w x I w`` of lower and upper body (axisymmetric about n)."""
    lo, up = platform.lower_leg, platform.upper_leg
    tl = (_axisym_apply(n, lo.inertia_transverse_kg_m2, lo.inertia_axial_kg_m2, alpha)
          + _cross(w, _axisym_apply(n, lo.inertia_transverse_kg_m2, lo.inertia_axial_kg_m2, w)))
    tu = (_axisym_apply(n, up.inertia_transverse_kg_m2, up.inertia_axial_kg_m2, alpha)
          + _cross(w, _axisym_apply(n, up.inertia_transverse_kg_m2, up.inertia_axial_kg_m2, w)))
    return tl, tu


def exact_generalised_inertia_force(platform: Platform, terms: ExactTerms, accel: Array,
                                    gravity_m_s2: Optional[float] = None
                                    ) -> Tuple[Array, Array, dict]:
    """Generalised inertia + gravity force of all bodies for accelerations (N, K, 6).

    Parameters
    ----------
    platform : Platform
    terms : ExactTerms
    accel : ndarray, shape (N, K, 6)
        Platform accelerations to evaluate at (K of them per sample).
    gravity_m_s2 : float, optional
        Override ``g`` (0 to drop gravity); default ``platform.gravity_m_s2``.

    Returns
    -------
    q_platform, q_legs : ndarray, shape (N, K, 6)
        ``sum_b J_vb^T m_b (a_b + g e_z) + J_wb^T (I_b alpha_b + w_b x I_b w_b)``
        of the top assembly and of the twelve leg bodies.
    bodies : dict
        Body accelerations and inertia torques (N, K, 6, 3) for the reactions.

    Notes
    -----
    Kane's equations ``J_l^T F + Q_friction = q_platform + q_legs``. The result is
    affine in ``accel``: the plant builds ``M`` and ``h`` from it.
    """
    g = platform.gravity_m_s2 if gravity_m_s2 is None else gravity_m_s2
    kin = terms.kin
    gz = g * _EZ
    q_plat = _platform_wrench(platform, kin.rotation[:, None], kin.twist[:, None], accel, g)
    a_l, a_u, alpha = _body_accels(terms, accel)
    n = kin.unit_vectors[:, None]
    w = kin.leg_angular_velocity_world[:, None]
    t_l, t_u = _leg_inertia_torques(platform, n, w, alpha)
    f_l = platform.lower_leg.mass_kg * (a_l + gz)
    f_u = platform.upper_leg.mass_kg * (a_u + gz)
    q_legs = (np.einsum('nlik,nqli->nqk', terms.jv_lower, f_l)
              + np.einsum('nlik,nqli->nqk', terms.jv_upper, f_u)
              + np.einsum('nlik,nqli->nqk', terms.jw_leg, t_l + t_u))
    bodies = {'a_lower': a_l, 'a_upper': a_u, 'alpha': alpha, 'f_lower': f_l,
              'f_upper': f_u, 'tau_lower': t_l, 'tau_upper': t_u}
    return q_plat, q_legs, bodies


def exact_joint_reactions(platform: Platform, terms: ExactTerms, bodies: dict,
                          axial_force_n: Array, tau_s: Array, tau_u: Array) -> Tuple[Array, Array]:
    """Per-leg Newton-Euler: joint forces for given axial forces and friction torques.

    Parameters
    ----------
    platform : Platform
    terms : ExactTerms
    bodies : dict
        From :func:`exact_generalised_inertia_force` (shapes (N, K, 6, 3)).
    axial_force_n : ndarray, shape (N, K, 6)
        Force along the leg between lower and upper body (screw, plus end stop).
    tau_s, tau_u : ndarray, shape (N, K, 6, 3)
        Friction torques on the leg at ``B`` and at ``T``.

    Returns
    -------
    f_base, f_top : ndarray, shape (N, K, 6, 3)
        Force of the base on the leg at ``B`` and of the platform on the leg at
        ``T``, world [N].

    Notes
    -----
    Moments about ``B`` of the whole leg: ``l n x f_T + tau_w w = H_B - tau_S -
    tau_U`` with ``H_B = sum r_b x m_b (a_b + g e_z) + I_b alpha + w x I_b w`` and
    ``w = u1 x y_leg`` the axis about which the U-joint transmits a constraint
    torque; the ``n`` component gives ``tau_w``, the rest ``f_T`` transverse.
    Axial balance of the upper body: ``f_T . n = m_u (a_u + g e_z) . n - F``.
    """
    kin = terms.kin
    n = kin.unit_vectors[:, None]
    l = kin.lengths_m[:, None]
    y = kin.leg_frames[:, None, :, :, 1]
    u1 = kin.ujoint_axes_world[:, None]
    d_l = platform.lower_leg.com_from_base_joint_m
    d_u = platform.upper_leg.com_from_top_joint_m
    f_l, f_u = bodies['f_lower'], bodies['f_upper']
    h_b = (_cross(d_l * n, f_l) + _cross((l - d_u)[..., None] * n, f_u)
           + bodies['tau_lower'] + bodies['tau_upper'])
    moment = h_b - tau_s - tau_u
    w_ax = _cross(u1, y)
    tau_w = _dot(moment, n) / _dot(w_ax, n)
    f_top = (_cross(moment - tau_w[..., None] * w_ax, n) / l[..., None]
             + (_dot(f_u, n) - axial_force_n)[..., None] * n)
    f_base = f_l + f_u - f_top
    return f_base, f_top


def exact_friction_generalised_force(platform: Platform, terms: ExactTerms, f_base: Array,
                                     f_top: Array) -> Tuple[Array, Array, Array]:
    """Joint friction torques on the legs and their generalised force.

    Parameters
    ----------
    platform : Platform
    terms : ExactTerms
    f_base, f_top : ndarray, shape (N, K, 6, 3)
        Joint reaction forces (:func:`exact_joint_reactions`).

    Returns
    -------
    q_friction : ndarray, shape (N, K, 6)
        Generalised friction force (applied; its power is <= 0).
    tau_s, tau_u : ndarray, shape (N, K, 6, 3)
        Friction torque on the leg at ``B`` (opposing ``w_leg``) and at ``T``
        (opposing ``w_leg - w_p``), ``c |f| dir_reg(w_rel)``.
    """
    jf = platform.joint_friction
    kin = terms.kin
    w = kin.leg_angular_velocity_world[:, None]
    w_rel = w - kin.twist[:, None, None, 3:]
    mag_b = np.sqrt(_dot(f_base, f_base))
    mag_t = np.sqrt(_dot(f_top, f_top))
    tau_s = -jf.spherical_m * mag_b[..., None] * regularised_direction(
        w, jf.regularisation_velocity_rad_s)
    tau_u = -jf.universal_m * mag_t[..., None] * regularised_direction(
        w_rel, jf.regularisation_velocity_rad_s)
    q = np.einsum('nlik,nqli->nqk', terms.jw_leg, tau_s + tau_u)
    q[..., 3:] -= tau_u.sum(axis=-2)               # reaction torque on the platform
    return q, tau_s, tau_u


def _exact(platform: Platform, terms: ExactTerms, accel: Array, friction: bool = True
           ) -> dict:
    """Exact inverse dynamics for accel (N, 6) with the friction fixed point."""
    acc = accel[:, None]
    q_plat, q_legs, bodies = exact_generalised_inertia_force(platform, terms, acc)
    jt = np.swapaxes(terms.leg_jacobian, -1, -2)[:, None]
    f_plat = _solve(jt, q_plat, 'exact inverse dynamics (J_l^T F = Q)')
    f_legs = _solve(jt, q_legs, 'exact inverse dynamics (J_l^T F = Q)')
    F_nf = f_plat + f_legs
    F = F_nf
    zero = np.zeros(acc.shape[:2] + (6, 3))
    tau_s, tau_u = zero, zero
    jf = platform.joint_friction
    iterations = 0
    if friction and (jf.spherical_m > 0.0 or jf.universal_m > 0.0):
        for iterations in range(1, FRICTION_MAX_ITERATIONS + 1):
            f_b, f_t = exact_joint_reactions(platform, terms, bodies, F, tau_s, tau_u)
            q_f, tau_s, tau_u = exact_friction_generalised_force(platform, terms, f_b, f_t)
            F_new = F_nf - _solve(jt, q_f, 'exact inverse dynamics (friction)')
            change = np.max(np.abs(F_new - F))
            F = F_new
            if change <= FRICTION_RTOL * np.max(np.abs(F)) + FRICTION_ATOL_N:
                break
        else:
            raise ConvergenceError(
                f'exact inverse dynamics: friction fixed point did not converge in '
                f'{FRICTION_MAX_ITERATIONS} iterations (last change {change:.3g} N).')
    f_b, f_t = exact_joint_reactions(platform, terms, bodies, F, tau_s, tau_u)
    return {'F': F[:, 0], 'platform': f_plat[:, 0], 'legs': f_legs[:, 0],
            'friction': (F - F_nf)[:, 0], 'f_base': f_b[:, 0], 'f_top': f_t[:, 0],
            'iterations': iterations}


# ------------------------------------------------------------------------- interface

def inverse_dynamics(platform: Platform, pose: ArrayLike, twist: ArrayLike, accel: ArrayLike,
                     model: str = 'enhanced') -> ForceBreakdown:
    """Axial leg forces for a demanded platform motion.

    Parameters
    ----------
    platform : Platform
    pose : array_like, shape (6,) or (N, 6)
        ``(x, y, z, roll, pitch, yaw)`` [m, rad], ``z`` heave from ``z_p0``.
    twist : array_like, shape as ``pose``
        ``(v_p, omega)`` world [m/s, rad/s].
    accel : array_like, shape as ``pose``
        ``(a_p, omega_dot)`` world [m/s^2, rad/s^2].
    model : {'rigid', 'enhanced', 'exact'}
        See the module docstring.

    Returns
    -------
    ForceBreakdown
        Forces with leading shape of ``pose``.

    Raises
    ------
    InvalidInputError
        Unknown model (the message lists the valid ones), bad shape, NaN/inf.
    SingularConfigurationError
        The leg Jacobian is singular at the pose.
    ConvergenceError
        ``exact``: the friction fixed point did not converge.

    Notes
    -----
    ``rigid``: ``J^T F = W`` (eqs 28, 30 without leg terms). ``enhanced``:
    eqs 25-31 as interpreted in docs/MODEL-dynamics.md. ``exact``: Kane's
    equations ``J_l^T F = Q_inertia - Q_friction``.
    """
    if model not in MODELS:
        raise InvalidInputError(f'model: unknown model {model!r}; valid models are '
                                f'{", ".join(repr(m) for m in MODELS)}.')
    P, lead = _flat6(pose, 'pose', None)
    V, _ = _flat6(twist, 'twist', P.shape[0])
    A, _ = _flat6(accel, 'accel', P.shape[0])

    def sh(a: Optional[Array]) -> Optional[Array]:
        return None if a is None else a.reshape(lead + a.shape[1:])

    if model == 'exact':
        terms = exact_terms(platform, P, V)
        res = _exact(platform, terms, A)
        F = res['F']
        top_axial = -_dot(res['f_top'], terms.kin.unit_vectors)
        return ForceBreakdown(
            model=model, axial_force_n=sh(F), platform_n=sh(res['platform']),
            legs_n=sh(res['legs']), friction_n=sh(res['friction']),
            top_joint_axial_force_n=sh(top_axial),
            top_joint_force_on_platform_n=sh(-res['f_top']),
            base_joint_force_on_leg_n=sh(res['f_base']),
            friction_iterations=int(res['iterations']))

    kin = inverse_kinematics(platform, P, V, A)
    W = _platform_wrench(platform, kin.rotation, V, A, platform.gravity_m_s2)
    F_rigid = _rigid(platform, kin, W)
    if model == 'rigid':
        zero = np.zeros_like(F_rigid)
        return ForceBreakdown(model=model, axial_force_n=sh(F_rigid), platform_n=sh(F_rigid),
                              legs_n=sh(zero), friction_n=sh(zero),
                              top_joint_axial_force_n=sh(F_rigid),
                              top_joint_force_on_platform_n=None,
                              base_joint_force_on_leg_n=None, friction_iterations=0)
    F, top_axial, passes = _enhanced(platform, kin, W)
    F_nf, _, _ = _enhanced(platform, kin, W, friction=False)
    return ForceBreakdown(model=model, axial_force_n=sh(F), platform_n=sh(F_rigid),
                          legs_n=sh(F_nf - F_rigid), friction_n=sh(F - F_nf),
                          top_joint_axial_force_n=sh(top_axial),
                          top_joint_force_on_platform_n=None, base_joint_force_on_leg_n=None,
                          friction_iterations=passes)


# ---------------------------------------------------------------------------- energy

def mechanical_energy(platform: Platform, pose: ArrayLike, twist: ArrayLike,
                      include_actuator_inertia: bool = False) -> Array:
    """Kinetic + potential energy of the mechanism [J], from body velocities.

    Parameters
    ----------
    platform : Platform
    pose, twist : array_like, shape (6,) or (N, 6)
    include_actuator_inertia : bool
        Add the rotor + screw spin energy ``1/2 J (2 pi l'/p)^2`` per leg.

    Returns
    -------
    ndarray, shape ``pose.shape[:-1]``
        ``KE + PE`` [J]; PE is ``m g z`` of every CoM (zero at ``z = 0``).

    Notes
    -----
    Independent of the Kane terms: CoM positions are built here from the joint
    positions (lower CoM ``B + d_l n``, upper ``T - d_u n``, platform
    ``p + R c``) and velocities from the kinematics' ``n'``, ``v_T`` and
    ``w_leg``; used by the power-balance test ``sum F l' = dE/dt``.
    """
    P, lead = _flat6(pose, 'pose', None)
    V, _ = _flat6(twist, 'twist', P.shape[0])
    kin = inverse_kinematics(platform, P, V)
    g = platform.gravity_m_s2
    lo, up = platform.lower_leg, platform.upper_leg
    R = kin.rotation
    c = np.einsum('nij,j->ni', R, platform.com_platform)
    w_p = V[:, 3:]
    v_c = V[:, :3] + _cross(w_p, c)
    i_c = np.einsum('nij,jk,nlk->nil', R, platform.inertia_com_platform, R)
    ke = 0.5 * platform.mass_kg * _dot(v_c, v_c) + 0.5 * _dot(
        w_p, np.einsum('nij,nj->ni', i_c, w_p))
    pe = platform.mass_kg * g * (kin.platform_position_world[:, 2] + c[:, 2])
    n = kin.unit_vectors
    w = kin.leg_angular_velocity_world
    x_l = platform.base_joints_world + lo.com_from_base_joint_m * n
    x_u = kin.top_joints_world - up.com_from_top_joint_m * n
    v_l = lo.com_from_base_joint_m * kin.unit_rates
    v_u = kin.top_joint_velocity_world - up.com_from_top_joint_m * kin.unit_rates
    iw_l = _axisym_apply(n, lo.inertia_transverse_kg_m2, lo.inertia_axial_kg_m2, w)
    iw_u = _axisym_apply(n, up.inertia_transverse_kg_m2, up.inertia_axial_kg_m2, w)
    ke = ke + (0.5 * lo.mass_kg * _dot(v_l, v_l) + 0.5 * up.mass_kg * _dot(v_u, v_u)
               + 0.5 * _dot(w, iw_l + iw_u)).sum(axis=-1)
    pe = pe + (g * (lo.mass_kg * x_l[..., 2] + up.mass_kg * x_u[..., 2])).sum(axis=-1)
    if include_actuator_inertia:
        from .actuator import reflected_inertia_kg  # local: actuator is optional here
        ke = ke + 0.5 * reflected_inertia_kg(platform.actuator) * (
            kin.length_rates_m_s ** 2).sum(axis=-1)
    return (ke + pe).reshape(lead)
