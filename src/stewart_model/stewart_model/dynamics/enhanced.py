"""The ``enhanced`` and ``enhanced_paper`` models: eqs 25-31 with the legs' loads.

The legs' inertia, weight and joint friction (Newton-Euler shortcut; docs/MODEL.md D-E1 ...
D-E11).

``enhanced`` is physically consistent (moment balance of the whole leg about ``B``, the upper
leg's share at ``T``, both joints' friction torques); ``enhanced_paper`` is eqs 26-27 as
printed. Linear in ``F``: the 6x6 system of eqs 28 + 30 is assembled and solved; the sign of
each joint's normal load is fixed by a short re-solve (:func:`enhanced_solve`).
"""

from __future__ import annotations

from typing import Any, Callable, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

from ..kinematics import ARRAY_OPS, Groups, Scalar
from .common import DynConstants, dirs_kernel, solve6_checked, solve6_columns, stack_legs

__all__ = ['enhanced_leg', 'enhanced_frictionless_leg', 'enhanced_friction_leg',
           'enhanced_kernel', 'enhanced_solve']

Array = NDArray[np.float64]


def enhanced_kernel(pose: Groups, vel: Groups, acc: Groups, w0: Scalar, w1: Scalar,
                    w2: Scalar, dc: DynConstants, legc: Groups, paper: bool,
                    signs: Optional[Sequence[Tuple[Any, Any]]], dirs: Groups) -> Groups:
    """Apply :func:`enhanced_leg` to every group.

    ``signs``: per group ``(s_b, s_t)``, or None for all compressive (``+1``).
    """
    if signs is None:
        return [enhanced_leg(pg, vg, ag, w0, w1, w2, dc, lc, paper, 1.0, 1.0, dg,
                             enhanced_frictionless_leg, enhanced_friction_leg)
                for pg, vg, ag, dg, lc in zip(pose, vel, acc, dirs, legc)]
    return [enhanced_leg(pg, vg, ag, w0, w1, w2, dc, lc, paper, sg[0], sg[1], dg,
                         enhanced_frictionless_leg, enhanced_friction_leg)
            for pg, vg, ag, sg, dg, lc in zip(pose, vel, acc, signs, dirs, legc)]


def enhanced_leg(pg: Sequence[Scalar], vg: Sequence[Scalar], ag: Sequence[Scalar],
                 w0: Scalar, w1: Scalar, w2: Scalar, dc: Any, lc: Sequence[Scalar],
                 paper: bool, s_b: Scalar, s_t: Scalar, dg: Sequence[Scalar],
                 frictionless_leg: Callable, friction_leg: Callable) -> Tuple[Scalar, ...]:
    """Per-leg terms of eqs 25-31 (enhanced model) for normal-load signs ``s_b``, ``s_t``.

    Lower leg: uniform slender rod hinged at ``B`` with zero axial inertia, so its
    angular momentum about ``B`` is ``I_B n x n'`` and its moment about ``B`` is
    ``H_l = n x X_l``, ``X_l = I_B n'' + m^l (l^l/2) g e_z``, ``I_B = m^l l^l^2/3``
    (eq 26; the spin terms ``I_B omega_s n'`` of ``I alpha`` and
    ``-I_B omega_s n'`` of ``omega x I omega`` cancel). Upper leg: point mass at
    ``l_a - l^u/2`` from ``B`` with ``B^u = m^u (a_T - (l^u/2) n'' + g e_z)``
    (eq 29, D-E4). A transverse moment ``n x X`` about ``B`` is carried by the
    transverse force ``-X_perp / lever`` the leg passes to the platform.

    ``paper=False`` (model ``enhanced``): moment balance of the whole leg about
    ``B``, ``X = X_l + (l_a - l^u/2) B^u``, ``lever = l_a``; the platform gets the
    axial part of ``B^u``; friction torques ``tau_S = -c^Sl N_B dir(omega_leg)``
    and ``tau_U = -c^Ul N_T dir(omega_leg - w)`` on the leg add
    ``(tau x n)/l_a`` at ``T`` (D-E2, D-E10, D-E11).
    ``paper=True`` (``enhanced_paper``): eqs 26-27 as printed, ``X = X_l``,
    ``lever = l_a - l^u``, the whole ``B^u`` at ``T``, ``tau_U`` only in eq 30.

    Normal loads ``N_B = s_b (F + m^l (g n_z - |n'|^2 l^l/2))`` (D-E1) and
    ``N_T = s_t (F - B^u . n)``; the U-joint torque ``-tau_U`` acts on the
    platform (D-E6). Per leg the force on the platform is
    ``F col_f + f_0`` and the moment about ``p`` ``F col_m + m_0``.

    ``dg``: the regularised directions of ``omega_leg`` and
    ``omega_leg - w`` (:func:`dirs_leg`). ``lc``: the leg constants
    (``LC_*``: ``m^l``, ``m^u``, ``c^Sl``, ``c^Ul``, ``I_B``, ``m^l (l^l/2) g``); ``dc``
    the platform-wide ones (``g``, ``l^l``, ``l^u``, ``any_friction``).

    ``frictionless_leg``, ``friction_leg``: :func:`enhanced_frictionless_leg` and
    :func:`enhanced_friction_leg` (compiled code passes their compiled copies).

    Returns per group ``col_f, col_m, f_0, m_0`` (3 each), then the
    friction-free ``n, r x n, f_0, m_0`` (3 each), ``N_B - s_b F`` and ``B^u . n``.
    """
    base = frictionless_leg(pg, vg, ag, dc, lc, paper)
    n0, n1, n2, rn0, rn1, rn2, g0, g1, g2, gm0, gm1, gm2, lax, bua, inv = base
    # One branch for all legs: a leg without friction gets zero friction terms.
    if not dc.any_friction:
        return (n0, n1, n2, rn0, rn1, rn2, g0, g1, g2, gm0, gm1, gm2,
                n0, n1, n2, rn0, rn1, rn2, g0, g1, g2, gm0, gm1, gm2, lax, bua)
    return (friction_leg(pg, lc, paper, s_b, s_t, dg, base)
            + (n0, n1, n2, rn0, rn1, rn2, g0, g1, g2, gm0, gm1, gm2, lax, bua))


def enhanced_frictionless_leg(pg: Sequence[Scalar], vg: Sequence[Scalar], ag: Sequence[Scalar],
                              dc: Any, lc: Sequence[Scalar], paper: bool
                              ) -> Tuple[Scalar, ...]:
    """Friction-free terms of :func:`enhanced_leg`: the leg's inertia and weight.

    Returns ``n, r x n, f_0, m_0`` (3 each), ``N_B - s_b F`` (``lax``), ``B^u . n``
    (``bua``) and ``inv``, the inverse lever (``1/(l_a - l^u)`` or ``1/l_a``).
    """
    g, hu, hl, l_u = dc.g, 0.5 * dc.l_u, 0.5 * dc.l_l, dc.l_u
    m_l, m_u, k, crod = lc[0], lc[1], lc[6], lc[7]
    r0, r1, r2, length, il, n0, n1, n2 = pg[0], pg[1], pg[2], pg[6], pg[7], pg[8], pg[9], pg[10]
    nd0, nd1, nd2 = vg[7], vg[8], vg[9]
    at0, at1, at2, ndd0, ndd1, ndd2 = ag[0], ag[1], ag[2], ag[4], ag[5], ag[6]
    X0, X1, X2 = k * ndd0, k * ndd1, k * ndd2 + crod
    b0 = m_u * (at0 - hu * ndd0)
    b1 = m_u * (at1 - hu * ndd1)
    b2 = m_u * (at2 - hu * ndd2 + g)
    bua = b0 * n0 + b1 * n1 + b2 * n2
    lax = m_l * (g * n2 - hl * (nd0 * nd0 + nd1 * nd1 + nd2 * nd2))
    if paper:
        inv = 1.0 / (length - l_u)
        d0, d1, d2 = b0, b1, b2
    else:
        arm = length - hu
        X0, X1, X2 = X0 + arm * b0, X1 + arm * b1, X2 + arm * b2
        inv = il
        d0, d1, d2 = bua * n0, bua * n1, bua * n2
    Xn = X0 * n0 + X1 * n1 + X2 * n2
    g0 = (Xn * n0 - X0) * inv - d0                       # friction-free f_0
    g1 = (Xn * n1 - X1) * inv - d1
    g2 = (Xn * n2 - X2) * inv - d2
    rn0, rn1, rn2 = r1 * n2 - r2 * n1, r2 * n0 - r0 * n2, r0 * n1 - r1 * n0
    gm0, gm1, gm2 = r1 * g2 - r2 * g1, r2 * g0 - r0 * g2, r0 * g1 - r1 * g0
    return (n0, n1, n2, rn0, rn1, rn2, g0, g1, g2, gm0, gm1, gm2, lax, bua, inv)


def enhanced_friction_leg(pg: Sequence[Scalar], lc: Sequence[Scalar], paper: bool,
                          s_b: Scalar, s_t: Scalar, dg: Sequence[Scalar],
                          base: Sequence[Scalar]) -> Tuple[Scalar, ...]:
    """``col_f, col_m, f_0, m_0`` of :func:`enhanced_leg` with the joints' friction.

    ``base``: the tuple of :func:`enhanced_frictionless_leg`.
    """
    cs, cu = lc[4], lc[5]
    r0, r1, r2 = pg[0], pg[1], pg[2]
    n0, n1, n2, g0, g1, g2 = base[0], base[1], base[2], base[6], base[7], base[8]
    lax, bua, inv = base[12], base[13], base[14]
    s0, s1, s2, u0, u1, u2 = dg[0], dg[1], dg[2], dg[3], dg[4], dg[5]
    ks = cs * s_b * inv                               # F coefficient of tau_S x n / l
    es0, es1, es2 = ks * (s1 * n2 - s2 * n1), ks * (s2 * n0 - s0 * n2), ks * (
        s0 * n1 - s1 * n0)
    kt = cu * s_t
    if paper:
        eu0 = eu1 = eu2 = 0.0
    else:
        ku = kt * inv
        eu0, eu1, eu2 = ku * (u1 * n2 - u2 * n1), ku * (u2 * n0 - u0 * n2), ku * (
            u0 * n1 - u1 * n0)
    cf0, cf1, cf2 = n0 - es0 - eu0, n1 - es1 - eu1, n2 - es2 - eu2
    f0 = g0 - lax * es0 + bua * eu0
    f1 = g1 - lax * es1 + bua * eu1
    f2 = g2 - lax * es2 + bua * eu2
    tm0, tm1, tm2 = kt * u0, kt * u1, kt * u2
    return (cf0, cf1, cf2,
            r1 * cf2 - r2 * cf1 + tm0, r2 * cf0 - r0 * cf2 + tm1,
            r0 * cf1 - r1 * cf0 + tm2,
            f0, f1, f2,
            r1 * f2 - r2 * f1 - bua * tm0, r2 * f0 - r0 * f2 - bua * tm1,
            r0 * f1 - r1 * f0 - bua * tm2)


def enhanced_solve(pose: Groups, vel: Groups, acc: Groups, w: Sequence[Scalar], W: Array,
                   dc: DynConstants, paper: bool) -> Tuple[Array, Array, Array, Array, int]:
    """Solve eqs 28 + 30 for F; returns (F, F without friction, F rigid, N_T, passes).

    Friction magnitude is ``c |N|``; the paper's linear form ``c N`` holds while
    the load is compressive, so the system is re-solved with the sign pattern
    found until it is stable (D-E7).
    """
    friction = dc.any_friction
    legc = dc.legs_a
    dirs = dirs_kernel(vel, w[0], w[1], w[2], dc.inv_reg, ARRAY_OPS)
    legs = enhanced_kernel(pose, vel, acc, w[0], w[1], w[2], dc, legc, paper, None, dirs)
    what = 'enhanced inverse dynamics (eqs 28, 30)'
    g = legs[0]                                              # arrays (N, 6 legs)
    lax, bua = g[24], g[25]
    JT = np.stack(g[12:18], axis=-2)                         # (N, 6 equations, 6 legs)
    B = np.empty(W.shape + (2,))
    B[..., 0] = W
    B[..., 1] = W - np.stack([x.sum(axis=-1) for x in g[18:24]], axis=-1)
    X = solve6_columns(JT, B, what)
    F_rigid, F_nf = X[..., 0], X[..., 1]
    if friction:
        F = solve6_checked(np.stack(g[0:6], axis=-2),
                           W - np.stack([x.sum(axis=-1) for x in g[6:12]], axis=-1), what)
    else:
        F = F_nf
    compressive = friction and bool((F + lax >= 0.0).all() and (F - bua >= 0.0).all())
    passes = 1
    if friction and not compressive:
        s_b = np.ones_like(F)
        s_t = np.ones_like(F)
        for _ in range(6):
            nb = np.where(F + lax >= 0.0, 1.0, -1.0)
            nt = np.where(F - bua >= 0.0, 1.0, -1.0)
            if np.array_equal(nb, s_b) and np.array_equal(nt, s_t):
                break
            s_b, s_t = nb, nt
            L = stack_legs(enhanced_kernel(pose, vel, acc, w[0], w[1], w[2], dc, legc,
                                           paper, [(s_b, s_t)], dirs))
            F = solve6_checked(np.swapaxes(L[..., 0:6], -1, -2),
                               W - L[..., 6:12].sum(axis=-2), what)
            passes += 1
    return F, F_nf, F_rigid, F - bua, passes


