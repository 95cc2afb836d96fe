"""The ``exact`` model: multibody inverse dynamics by Kane's method.

Platform + per leg a lower body (rotating about ``B_i``) and an upper body (sliding along
the leg with the same angular velocity), general CoM distances and axisymmetric inertias,
the leg spin imposed by the U-joint, Coulomb friction torques at both joints whose
magnitudes ``c |reaction|`` come from a per-leg Newton-Euler solve, iterated to a fixed
point. The state terms (:class:`ExactState`: partial velocities, ``M``, ``h``) are shared
with the plant (:mod:`stewart_model.plant_dynamics`), which integrates the same model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

from ..errors import ConvergenceError
from ..geometry import Platform
from ..kinematics import (ARRAY_OPS, Groups, LegKinematics, Scalar, accel_kernel, angular_kernel,
                          inverse_kinematics, kin_constants, pose_array, sample_parts,
                          velocity_kernel)
from .common import (DynConstants, dirs_kernel, dyn_constants, flat6, platform_kernel,
                     platform_world_inertia, platform_matrix, solve6_checked, stack_legs)

__all__ = ['FRICTION_RTOL', 'FRICTION_ATOL_N', 'FRICTION_MAX_ITERATIONS', 'ExactState',
           'exact_state', 'exact_solve', 'ExactTerms', 'exact_terms',
           'exact_generalised_inertia_force', 'exact_joint_reactions',
           'exact_friction_generalised_force', 'rest_accels_leg', 'accel_sum_leg', 'loads_leg',
           'reactions_leg', 'friction_leg', 'loads_at', 'friction_pass']

Array = NDArray[np.float64]

#: Fixed-point tolerance of the exact model's friction loop, relative to max |F|.
FRICTION_RTOL = 1e-10
#: Absolute floor of that tolerance [N].
FRICTION_ATOL_N = 1e-9
#: Iteration cap of the friction loop (it contracts by ~c/l ~ 1e-3 per pass).
FRICTION_MAX_ITERATIONS = 50


#
# Per-leg data of the exact model travels as *groups* like the kinematics levels (one
# tuple of arrays (N, 6 legs); compiled code passes one leg's floats to the ``*_leg``):
#   accelerations: a_lower(0-2), a_upper(3-5), alpha_leg(6-8)
#   loads:         f_lower(0-2), f_upper(3-5), tau(6-8)   (f = m (a + g e_z),
#                  tau = I alpha + w x I w)
#   reactions:     f_base(0-2) on the leg at B, f_top(3-5) of the platform on the leg at T
#   torques:       tau_S(0-2), tau_U(3-5) friction torques on the leg at B and T
#   directions:    dir(w_leg)(0-2), dir(w_leg - w_p)(3-5)



def rest_accels_leg(ag: Sequence[Scalar], gg: Sequence[Scalar], d_l: float,
                    d_u: float) -> Tuple[Scalar, ...]:
    """Return the body accelerations at zero platform acceleration, one group.

    Lower CoM ``d_l n''``, upper CoM ``a_T - d_u n''``, leg ``omega_leg'`` (velocity-product
    terms).
    """
    at0, at1, at2, dd0, dd1, dd2 = ag[0], ag[1], ag[2], ag[4], ag[5], ag[6]
    return (d_l * dd0, d_l * dd1, d_l * dd2,
            at0 - d_u * dd0, at1 - d_u * dd1, at2 - d_u * dd2, gg[1], gg[2], gg[3])


def rest_accels_kernel(pose: Groups, acc: Groups, ang: Groups, d_l: float,
                       d_u: float) -> Groups:
    """:func:`rest_accels_leg` of every group."""
    return [rest_accels_leg(ag, gg, d_l, d_u) for ag, gg in zip(acc, ang)]


def accel_sum_leg(ac: Sequence[Scalar], dd: Sequence[Scalar]) -> Tuple[Scalar, ...]:
    """Body accelerations (9) at rest plus the part ``dd`` due to the platform acceleration."""
    return (ac[0] + dd[0], ac[1] + dd[1], ac[2] + dd[2], ac[3] + dd[3], ac[4] + dd[4],
            ac[5] + dd[5], ac[6] + dd[6], ac[7] + dd[7], ac[8] + dd[8])


def loads_leg(pg: Sequence[Scalar], vg: Sequence[Scalar], ac: Sequence[Scalar],
              lc: Sequence[Scalar], g: float) -> Tuple[Scalar, ...]:
    """Body loads of one group for body accelerations ``ac`` (lower, upper, leg angular).

    ``f_l = m_l (a_l + g e_z)``, ``f_u = m_u (a_u + g e_z)``,
    ``tau = I alpha + w x I w`` with ``I = it E + da n n^T`` (axisymmetric about
    ``n``; lower + upper body, or one of them), ``w = w_leg``, ``n . w = omega_s``.
    ``lc``: ``(m_l, m_u, it, da, ...)`` (``LC_*`` layout).
    """
    m_l, m_u, it, da = lc[0], lc[1], lc[2], lc[3]
    n0, n1, n2 = pg[8], pg[9], pg[10]
    sp, w0, w1, w2 = vg[10], vg[11], vg[12], vg[13]
    l0, l1, l2, u0, u1, u2, al0, al1, al2 = (ac[0], ac[1], ac[2], ac[3], ac[4], ac[5],
                                             ac[6], ac[7], ac[8])
    na = (n0 * al0 + n1 * al1 + n2 * al2) * da
    ds = da * sp
    iw0, iw1, iw2 = it * w0 + ds * n0, it * w1 + ds * n1, it * w2 + ds * n2
    return (m_l * l0, m_l * l1, m_l * (l2 + g), m_u * u0, m_u * u1, m_u * (u2 + g),
            it * al0 + na * n0 + w1 * iw2 - w2 * iw1,
            it * al1 + na * n1 + w2 * iw0 - w0 * iw2,
            it * al2 + na * n2 + w0 * iw1 - w1 * iw0)


def loads_kernel(pose: Groups, vel: Groups, accs: Groups, delta: Optional[Groups],
                 legc: Groups, g: float) -> Groups:
    """Apply :func:`loads_leg` to every group for accelerations ``accs``.

    Plus ``delta``, the part due to ``u'`` (:func:`accel_sum_leg`).
    """
    if delta is None:
        return [loads_leg(pg, vg, ac, lc, g) for pg, vg, ac, lc in zip(pose, vel, accs, legc)]
    return [loads_leg(pg, vg, accel_sum_leg(ac, dd), lc, g)
            for pg, vg, ac, dd, lc in zip(pose, vel, accs, delta, legc)]


def reactions_leg(pg: Sequence[Scalar], ld: Sequence[Scalar], F: Scalar,
                  tq: Optional[Sequence[Scalar]], d_l: float, d_u: float
                   ) -> Tuple[Scalar, ...]:
    """Per-leg Newton-Euler: base and top joint forces for the axial force ``F``.

    Moments of the whole leg about ``B``: ``l n x f_T + tau_w w = H_B - tau_S - tau_U``
    with ``H_B = n x (d_l f_l + (l - d_u) f_u) + tau`` and ``w = u1 x y_leg = m``
    the axis about which the U-joint transmits a constraint torque
    (``m . n = |s|``); the ``n`` component gives ``tau_w``, the rest ``f_T``
    transverse. Axial balance of the upper body: ``f_T . n = f_u . n - F``.
    ``f_B = f_l + f_u - f_T``. ``tq``: the friction torques ``(tau_S, tau_U)``, or
    None for none.
    """
    length, il, n0, n1, n2 = pg[6], pg[7], pg[8], pg[9], pg[10]
    m0, m1, m2, isg = pg[17], pg[18], pg[19], pg[20]
    fl0, fl1, fl2, fu0, fu1, fu2, t0, t1, t2 = (ld[0], ld[1], ld[2], ld[3], ld[4], ld[5],
                                                ld[6], ld[7], ld[8])
    lu = length - d_u
    x0, x1, x2 = d_l * fl0 + lu * fu0, d_l * fl1 + lu * fu1, d_l * fl2 + lu * fu2
    h0 = n1 * x2 - n2 * x1 + t0
    h1 = n2 * x0 - n0 * x2 + t1
    h2 = n0 * x1 - n1 * x0 + t2
    if tq is not None:
        h0 = h0 - tq[0] - tq[3]
        h1 = h1 - tq[1] - tq[4]
        h2 = h2 - tq[2] - tq[5]
    tw = (h0 * n0 + h1 * n1 + h2 * n2) * isg
    h0, h1, h2 = h0 - tw * m0, h1 - tw * m1, h2 - tw * m2
    ax = fu0 * n0 + fu1 * n1 + fu2 * n2 - F
    ft0 = (h1 * n2 - h2 * n1) * il + ax * n0
    ft1 = (h2 * n0 - h0 * n2) * il + ax * n1
    ft2 = (h0 * n1 - h1 * n0) * il + ax * n2
    return (fl0 + fu0 - ft0, fl1 + fu1 - ft1, fl2 + fu2 - ft2, ft0, ft1, ft2)


def reactions_kernel(pose: Groups, loads: Groups, forces: Sequence[Scalar],
                     torques: Optional[Groups], d_l: float, d_u: float) -> Groups:
    """:func:`reactions_leg` of every group (``forces``: per group ``F``)."""
    if torques is None:
        return [reactions_leg(pg, ld, F, None, d_l, d_u)
                for pg, ld, F in zip(pose, loads, forces)]
    return [reactions_leg(pg, ld, F, tq, d_l, d_u)
            for pg, ld, F, tq in zip(pose, loads, forces, torques)]


def friction_leg(rg: Sequence[Scalar], dg: Sequence[Scalar], c_s: Scalar, c_u: Scalar,
                 sqrt: Any) -> Tuple[Scalar, ...]:
    """Joint friction torques on the leg at ``B`` and ``T``, one group.

    ``tau_S = -c^Sl |f_B| dir(w_leg)``, ``tau_U = -c^Ul |f_T| dir(w_leg - w_p)``.
    """
    b0, b1, b2, t0, t1, t2 = rg[0], rg[1], rg[2], rg[3], rg[4], rg[5]
    kb = -c_s * sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    kt = -c_u * sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    return (kb * dg[0], kb * dg[1], kb * dg[2], kt * dg[3], kt * dg[4], kt * dg[5])


def friction_kernel(reactions: Groups, dirs: Groups, legc: Groups, sqrt: Any) -> Groups:
    """Apply :func:`friction_leg` to every group.

    Per-leg ``c^Sl``, ``c^Ul`` from ``legc``: ``LC_C_S``, ``LC_C_U``.
    """
    return [friction_leg(rg, dg, lc[4], lc[5], sqrt)
            for rg, dg, lc in zip(reactions, dirs, legc)]


def _component_major(groups: Groups, k0: int, k1: int) -> Array:
    """Entries ``k0:k1`` of every leg as (N, (k1 - k0) * 6), index ``6 c + leg``."""
    return np.concatenate(groups[0][k0:k1], axis=-1)


def _split_legs(x: Array, k: int) -> Groups:
    """(..., 6 k) component-major -> the group of k entries per leg."""
    return [tuple(x[..., 6 * c:6 * c + 6] for c in range(k))]


def _leg_values(groups: Groups, k: int) -> Array:
    """Entry ``k`` of every leg, (N, 6)."""
    return groups[0][k]


class ExactState:
    """State-dependent terms of the exact model for a batch of ``N`` samples.

    ``...`` below is ``(N,)`` (``(N, K)`` for :class:`_SubState`'s broadcast).

    Attributes
    ----------
    pose, vel, acc, ang : groups
        Kinematics at (pose, twist) with zero platform acceleration.
    Y : ndarray (..., 6, 54)
        Partial velocities (rows: unit twists) of ``[v_lower, v_upper, w_leg]``
        (component-major, index ``6 c + leg`` within each block), from the
        velocity kernel at the six unit twists.
    Ysp : ndarray (..., 6, 6)
        Partial velocities of the leg spin ``n . w_leg``.
    Jt : ndarray (..., 6, 6)
        ``J_l^T`` (rows: twist components, columns: legs).
    M_p, h_p, M_l, h_l : ndarray (..., 6, 6) and (..., 6)
        ``Q(u') = (M_p + M_l) u' + h_p + h_l`` of the top assembly and the legs.
    acc0, loads0, dirs : groups
        Body accelerations and loads at zero platform acceleration; friction
        directions.
    ldot, lddot0, length : ndarray (..., 6)
        ``l'``, ``l''`` at zero platform acceleration, ``l``.
    """

    __slots__ = ('dc', 'pose', 'vel', 'acc', 'ang', 'Y', 'Ysp', 'Jt', 'M_p', 'h_p',
                 'M_l', 'h_l', 'acc0', 'loads0', 'dirs', 'ldot', 'lddot0', 'length')

    dc: DynConstants
    pose: Groups
    vel: Groups
    acc: Groups
    ang: Groups
    Y: Array
    Ysp: Array
    Jt: Array
    M_p: Array
    h_p: Array
    M_l: Array
    h_l: Array
    acc0: Groups
    loads0: Groups
    dirs: Groups
    ldot: Array
    lddot0: Array
    length: Array

    @property
    def M(self) -> Array:
        return self.M_p + self.M_l

    @property
    def h(self) -> Array:
        return self.h_p + self.h_l


def _velocities_and_partials(kc: Any, P: Array, V: Array) -> Tuple[Any, ...]:
    """Rotation, pose and velocity groups at ``(P, V)`` (N, 6), and the partial velocities.

    Returns ``(R, pose, vel, vel6, w)``: ``vel6`` the velocity kernel at the six unit twists
    (the partial velocities, (N, 6 twists, 6 legs)), ``w`` the angular velocity's (N, 1)
    components. The actual twist and the unit twists go through the kernel at once.
    """
    R, pose = pose_array(kc, P)
    U = np.empty(P.shape[:-1] + (7, 6))
    U[..., 0, :] = V
    U[..., 1:, :] = np.eye(6)
    vel7 = velocity_kernel([tuple(a[:, None, :] for a in pose[0])],
                           *(U[..., k:k + 1] for k in range(6)))[0]   # (N, 7, 6)
    vel = [tuple(a[:, 0, :] for a in vel7)]
    return R, pose, vel, tuple(a[:, 1:, :] for a in vel7), sample_parts(V)[3:]


def exact_state(platform: Platform, P: Array, V: Array,
                g: Optional[float] = None) -> ExactState:
    """Build :class:`ExactState` for batches of poses and twists (N, 6).

    Notes
    -----
    Partial velocities come from the velocity kernel evaluated at the six unit
    twists (velocity kinematics are exactly linear in the twist), so no
    velocity equation is re-derived here. Body CoM velocities: lower
    ``v = d_l n'``, upper ``v = v_T - d_u n'`` (CoM at ``d_u`` below ``T``).
    ``M_l = sum_b m_b J_vb^T J_vb + J_w^T I J_w`` with ``I = I_t E + (I_a - I_t) n n^T``
    (lower + upper), ``h_l`` the Kane terms at zero platform acceleration.
    """
    kc, dc = kin_constants(platform), dyn_constants(platform, g)
    st = ExactState()
    st.dc = dc
    d_l, d_u = dc.d_l, dc.d_u
    R, pose, vel, vel6, w = _velocities_and_partials(kc, P, V)
    nd, vt, wl = vel6[7:10], vel6[3:6], vel6[11:14]
    Y = np.concatenate([d_l * nd[0], d_l * nd[1], d_l * nd[2],
                        vt[0] - d_u * nd[0], vt[1] - d_u * nd[1], vt[2] - d_u * nd[2],
                        wl[0], wl[1], wl[2]], axis=-1)                # (..., 6, 54)
    Ysp, Jt = vel6[10], vel6[6]
    acc = accel_kernel(pose, vel, w[0], w[1], w[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ang = angular_kernel(pose, vel, acc, w[0], w[1], w[2], 0.0, 0.0, 0.0)
    st.pose, st.vel, st.acc, st.ang = pose, vel, acc, ang
    st.Y, st.Ysp, st.Jt = Y, Ysp, Jt
    da = dc.da_uniform
    YspT = np.swapaxes(Ysp, -1, -2)
    st.M_l = (np.matmul(Y * dc.weights, np.swapaxes(Y, -1, -2))
              + (da * np.matmul(Ysp, YspT) if da is not None
                 else np.matmul(Ysp * dc.da, YspT)))
    st.acc0 = rest_accels_kernel(pose, acc, ang, d_l, d_u)
    st.loads0 = loads_kernel(pose, vel, st.acc0, None, dc.legs_a, dc.g)
    G = _component_major(st.loads0, 0, 9)
    st.h_l = np.matmul(Y, G[..., None])[..., 0]
    Mp, hp = platform_kernel(R, w[0], w[1], w[2], dc, platform_world_inertia)
    st.M_p, st.h_p = platform_matrix(Mp, hp)
    st.dirs = dirs_kernel(vel, w[0], w[1], w[2], dc.inv_reg, ARRAY_OPS)
    st.ldot, st.lddot0, st.length = _leg_values(vel, 6), _leg_values(acc, 3), _leg_values(pose, 6)
    return st


def deltas(st: Any, accel: Array) -> Groups:
    """Body accelerations due to the platform acceleration, ``J_b accel``, as groups."""
    return _split_legs(np.matmul(accel[..., None, :], st.Y)[..., 0, :], 9)


def loads_at(st: Any, accel: Array) -> Groups:
    """Body loads (lower + upper inertia) at platform acceleration ``accel`` (..., 6)."""
    dc = st.dc
    return loads_kernel(st.pose, st.vel, st.acc0, deltas(st, accel), dc.legs_a, dc.g)


def friction_q(st: Any, torques: Groups) -> Array:
    """Generalised friction force ``J_w^T (tau_S + tau_U) - [0; sum tau_U]`` (applied)."""
    t = torques[0]
    T = np.concatenate([t[0] + t[3], t[1] + t[4], t[2] + t[5]], axis=-1)
    q = np.matmul(st.Y[..., 36:54], T[..., None])[..., 0]
    q[..., 3] -= t[3].sum(axis=-1)
    q[..., 4] -= t[4].sum(axis=-1)
    q[..., 5] -= t[5].sum(axis=-1)
    return q


def friction_pass(st: Any, loads: Groups, F: Array, torques: Optional[Groups]
                   ) -> Tuple[Groups, Groups, Array]:
    """Reactions for axial forces ``F`` and friction torques, the new torques and ``Q_fric``."""
    dc = st.dc
    reactions = reactions_kernel(st.pose, loads, [F], torques, dc.d_l, dc.d_u)
    new = friction_kernel(reactions, st.dirs, dc.legs_a, np.sqrt)
    return reactions, new, friction_q(st, new)


def _matvec(M: Array, x: Array) -> Array:
    """``M x`` for stacks of matrices (..., 6, 6) and vectors (..., 6)."""
    return np.matmul(M, x[..., None])[..., 0]


def exact_solve(st: ExactState, accel: Array, friction: bool = True) -> Dict[str, Any]:
    """Exact inverse dynamics at platform accelerations (N, 6) with the friction fixed point."""
    dc = st.dc
    Jt = st.Jt
    what = 'exact inverse dynamics (J_l^T F = Q)'
    q_p = _matvec(st.M_p, accel) + st.h_p
    q_l = _matvec(st.M_l, accel) + st.h_l
    def solve(b: Array) -> Array:
        return solve6_checked(Jt, b, what)
    f_plat, f_legs = solve(q_p), solve(q_l)
    F_nf = f_plat + f_legs
    F = F_nf
    loads = loads_at(st, accel)
    torques = None
    iterations = 0
    if friction and dc.any_friction:
        for iterations in range(1, FRICTION_MAX_ITERATIONS + 1):
            _, torques, q_f = friction_pass(st, loads, F, torques)
            F_new = F_nf - solve(q_f)
            change = np.max(np.abs(F_new - F))
            F = F_new
            if change <= FRICTION_RTOL * np.max(np.abs(F)) + FRICTION_ATOL_N:
                break
        else:
            raise ConvergenceError(
                f'exact inverse dynamics: friction fixed point did not converge in '
                f'{FRICTION_MAX_ITERATIONS} iterations (last change {change:.3g} N).')
    reactions = reactions_kernel(st.pose, loads, [F], torques, dc.d_l, dc.d_u)
    R = stack_legs(reactions)                                      # (..., 6, 6)
    n = np.stack([_leg_values(st.pose, k) for k in (8, 9, 10)], axis=-1)
    f_top = R[..., 3:6]
    return {'F': F, 'platform': f_plat, 'legs': f_legs, 'friction': F - F_nf,
            'f_base': R[..., 0:3], 'f_top': f_top, 'top_axial': -(f_top * n).sum(axis=-1),
            'iterations': iterations}


# ---------------------------------------------------- exact: public building blocks

@dataclass(frozen=True, eq=False)
class ExactTerms:
    """Configuration- and velocity-dependent terms of the exact model (flat batch N).

    Built by :func:`exact_terms` from the kinematics at the actual twist and the
    six unit twists (partial velocities), at zero platform acceleration.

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
    state : object
        The internal terms these arrays were taken from (used by the functions
        below).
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
    state: Any = field(default=None, repr=False)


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
    P, _ = flat6(pose, 'pose', None)
    V, _ = flat6(twist, 'twist', P.shape[0])
    st = exact_state(platform, P, V)
    N = P.shape[0]

    def partial(k: int) -> Array:          # Y block k (N, 6 twists, 18) -> (N, 6 legs, 3, 6)
        return st.Y[..., 18 * k:18 * k + 18].reshape(N, 6, 3, 6).transpose(0, 3, 2, 1)

    a0 = st.acc0[0]
    return ExactTerms(
        kin=inverse_kinematics(platform, P, V), leg_jacobian=np.swapaxes(st.Jt, -1, -2),
        jv_lower=partial(0), jv_upper=partial(1), jw_leg=partial(2),
        a_lower0=np.stack(a0[0:3], axis=-1), a_upper0=np.stack(a0[3:6], axis=-1),
        alpha0=np.stack(a0[6:9], axis=-1), lddot0=st.lddot0, state=st)


def _state_of(platform: Platform, terms: ExactTerms, g: Optional[float]) -> ExactState:
    st = terms.state
    if st is None or (g is not None and float(g) != st.dc.g):
        st = exact_state(platform, np.asarray(terms.kin.pose).reshape(-1, 6),
                         np.asarray(terms.kin.twist).reshape(-1, 6), g)
    return st


class _SubState:
    """An :class:`ExactState` (batch N) broadcast over K accelerations per sample."""

    def __init__(self, st: ExactState) -> None:
        def up(groups: Groups) -> Groups:
            return [tuple(a[:, None] for a in groups[0])]
        self.dc = st.dc
        self.Y = st.Y[:, None]
        self.pose, self.vel, self.acc0, self.dirs = (up(st.pose), up(st.vel), up(st.acc0),
                                                     up(st.dirs))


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
        ``a_lower``, ``a_upper``, ``alpha`` (body accelerations), ``f_lower``,
        ``f_upper`` (``m (a + g e_z)``), ``tau_lower``, ``tau_upper``
        (``I alpha + w x I w``), each (N, K, 6, 3), for the reactions.

    Notes
    -----
    Kane's equations ``J_l^T F + Q_friction = q_platform + q_legs``, affine in
    ``accel``: ``q = M accel + h`` with ``M``, ``h`` built once per state
    (:func:`exact_state`); the plant uses the same ``M`` and ``h``.
    """
    st = _state_of(platform, terms, gravity_m_s2)
    acc = np.asarray(accel, dtype=float)
    q_p = np.einsum('nij,nkj->nki', st.M_p, acc) + st.h_p[:, None]
    q_l = np.einsum('nij,nkj->nki', st.M_l, acc) + st.h_l[:, None]
    sub = _SubState(st)
    d = deltas(sub, acc)[0]
    a = [tuple(x + y for x, y in zip(sub.acc0[0], d))]
    dc = st.dc
    # Each body's own inertia (lower: it_l, upper: it_u) in the LC_* layout
    lower = loads_kernel(sub.pose, sub.vel, a, None,
                          [(dc.m_l, dc.m_u, dc.it_l, dc.ia_l - dc.it_l)], dc.g)[0]
    upper = loads_kernel(sub.pose, sub.vel, a, None,
                          [(dc.m_l, dc.m_u, dc.it_u, dc.ia_u - dc.it_u)], dc.g)[0]

    def vec(t: Sequence[Array]) -> Array:
        return np.stack(t, axis=-1)
    bodies = {'a_lower': vec(a[0][0:3]), 'a_upper': vec(a[0][3:6]), 'alpha': vec(a[0][6:9]),
              'f_lower': vec(lower[0:3]), 'f_upper': vec(lower[3:6]),
              'tau_lower': vec(lower[6:9]), 'tau_upper': vec(upper[6:9])}
    return q_p, q_l, bodies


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
    See :func:`reactions_kernel`.
    """
    st = _state_of(platform, terms, None)
    sub = _SubState(st)

    def comps(a: Array) -> Tuple[Array, ...]:
        a = np.asarray(a, dtype=float)
        return a[..., 0], a[..., 1], a[..., 2]
    tau = np.asarray(bodies['tau_lower'], float) + np.asarray(bodies['tau_upper'], float)
    loads = [comps(bodies['f_lower']) + comps(bodies['f_upper']) + comps(tau)]
    torques = [comps(tau_s) + comps(tau_u)]
    r = reactions_kernel(sub.pose, loads, [np.asarray(axial_force_n, float)], torques,
                         st.dc.d_l, st.dc.d_u)[0]
    return np.stack(r[0:3], axis=-1), np.stack(r[3:6], axis=-1)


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
    st = _state_of(platform, terms, None)
    sub = _SubState(st)
    fb, ft = np.asarray(f_base, float), np.asarray(f_top, float)
    reactions = [(fb[..., 0], fb[..., 1], fb[..., 2], ft[..., 0], ft[..., 1], ft[..., 2])]
    torques = friction_kernel(reactions, sub.dirs, st.dc.legs_a, np.sqrt)
    t = torques[0]
    return (friction_q(sub, torques), np.stack(t[0:3], axis=-1), np.stack(t[3:6], axis=-1))


