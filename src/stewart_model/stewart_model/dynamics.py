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
    The paper's eqs 25-31 (Newton-Euler shortcut), physically consistent:
    slender-rod lower leg pivoting at ``B_i``, point-mass upper leg at
    ``l_a - l^u/2``; the transverse force the leg exchanges with the platform at
    ``T_i`` follows from the moment balance of the *whole* leg about ``B_i``
    (lever arm ``l_a``, D-E2), so it carries the share ``(l_a - l^u/2)/l_a`` of
    the upper leg's transverse load (D-E10) and reacts both joints' friction
    torques (D-E11). Spherical- and universal-joint friction with a regularised
    direction. Linear in ``F``: the 6x6 system of eqs 28 + 30 is assembled and
    solved; the sign of each joint's normal load is fixed by a short re-solve.
``enhanced_paper``
    Eqs 26-27 as printed: the lower leg's moment about ``B_i`` divided by the
    lever arm ``l_a - l^u`` (``B_i`` to the nut), the upper leg's whole load
    passed to the platform at ``T_i``, U-joint friction only as a platform
    torque. Kept for comparison with the paper (docs/MODEL.md, D-E2).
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

Implementation
--------------
As in :mod:`stewart_model.kinematics`, each equation is written once in a
per-leg kernel that runs on Python floats (one sample, per leg) or on numpy
arrays (legs, samples, stacks of twists); see docs/PERFORMANCE.md.
"""

from __future__ import annotations

import math
import weakref
from itertools import chain as _chain_it
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConvergenceError, InvalidInputError, SingularConfigurationError
from .geometry import Platform
from .kinematics import (_ARRAY, _FLOAT, CHUNK_SAMPLES, Groups, LegKinematics, Scalar, _Ops,
                         _accel_kernel, _angular_kernel, _as_samples, _cross, _dot,
                         _jacobian_rows, _kin_constants, _pose_array, _pose_float,
                         _rotation_parts, _sample_parts, _velocity_kernel,
                         inverse_kinematics)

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

MODELS: Tuple[str, ...] = ('rigid', 'enhanced', 'enhanced_paper', 'exact')
"""Valid values of ``model`` in :func:`inverse_dynamics`."""

#: Fixed-point tolerance of the exact model's friction loop, relative to max |F|.
FRICTION_RTOL = 1e-10
#: Absolute floor of that tolerance [N].
FRICTION_ATOL_N = 1e-9
#: Iteration cap of the friction loop (it contracts by ~c/l ~ 1e-3 per pass).
FRICTION_MAX_ITERATIONS = 50

_chain = _chain_it.from_iterable
_Z = 0.0            # the zero entries of the platform inertia (skipped in products)


# ------------------------------------------------------------------- constants

# Per-leg constants travel as *groups* like the kinematics levels (six per-leg tuples of
# floats for one sample, one tuple of (6,) arrays otherwise), so a kernel reads leg i's
# values where it reads leg i's kinematics. Layout of a leg-constants group:
LC_M_L, LC_M_U, LC_IT, LC_DA, LC_C_S, LC_C_U, LC_ROD_K, LC_ROD_C = range(8)
#: Number of entries of a leg-constants group (the compiled leg table carries them too).
LC_SIZE = 8


class _DynConstants:
    """Mass properties and friction laws laid out for the kernels (once per platform).

    Platform-wide scalars (gravity, top assembly, leg lengths and centre-of-mass
    distances, regularisation) are attributes; the per-leg values (masses,
    inertias, friction lengths) are (6,) arrays and, for the kernels, the groups
    ``legs_f`` (six tuples of floats) and ``legs_a`` (one tuple of (6,) arrays, or
    floats where all legs agree) with the layout ``LC_*``.
    """

    __slots__ = ('g', 'mass', 'com', 'inertia', 'd_l', 'l_l', 'd_u', 'l_u', 'inv_reg',
                 'm_l', 'm_u', 'it_l', 'ia_l', 'it_u', 'ia_u', 'it', 'da', 'c_s', 'c_u',
                 'rod_k', 'rod_c', 'any_friction', 'da_uniform', 'weights', 'legs_f',
                 'legs_a', '_table', '__weakref__')

    def __init__(self, platform: Platform, g: Optional[float] = None) -> None:
        lo, up, jf = platform.lower_leg, platform.upper_leg, platform.joint_friction
        pl = platform.per_leg
        self.g = float(platform.gravity_m_s2) if g is None else float(g)
        self.mass = float(platform.mass_kg)
        self.com = tuple(float(c) for c in platform.com_platform)
        self.inertia = tuple(float(x) for x in np.asarray(platform.inertia_com_platform).ravel())
        self.d_l, self.l_l = float(lo.com_from_base_joint_m), float(lo.length_m)
        self.d_u, self.l_u = float(up.com_from_top_joint_m), float(up.length_m)
        self.inv_reg = 1.0 / float(jf.regularisation_velocity_rad_s)
        # Per leg, elementwise IEEE operations: six equal values give exactly the numbers
        # one scalar gave.
        self.m_l, self.m_u = np.array(pl.lower_mass_kg), np.array(pl.upper_mass_kg)
        self.it_l, self.ia_l = (np.array(pl.lower_inertia_transverse_kg_m2),
                                np.array(pl.lower_inertia_axial_kg_m2))
        self.it_u, self.ia_u = (np.array(pl.upper_inertia_transverse_kg_m2),
                                np.array(pl.upper_inertia_axial_kg_m2))
        # Lower and upper body turn together: their inertias add (axisymmetric about n).
        self.it = self.it_l + self.it_u
        self.da = (self.ia_l + self.ia_u) - self.it
        self.c_s = np.array(pl.spherical_friction_m)
        self.c_u = np.array(pl.universal_friction_m)
        self.any_friction = bool((self.c_s > 0.0).any() or (self.c_u > 0.0).any())
        # enhanced: uniform slender rod hinged at B, I_B = m l^2/3 (eq 26)
        self.rod_k = self.m_l * self.l_l ** 2 / 3.0
        self.rod_c = self.m_l * self.l_l / 2.0 * self.g
        # exact: weights of the Kane mass matrix over [v_lower, v_upper, w_leg] x 6 legs,
        # component-major (index 6 c + leg within each block of 18)
        self.weights = np.concatenate([np.tile(self.m_l, 3), np.tile(self.m_u, 3),
                                       np.tile(self.it, 3)])
        # One axial-minus-transverse inertia for all legs: the mass matrix keeps its
        # scalar product (the numbers of a platform-wide parameter, bit for bit).
        self.da_uniform = float(self.da[0]) if (self.da == self.da[0]).all() else None
        cols = (self.m_l, self.m_u, self.it, self.da, self.c_s, self.c_u, self.rod_k,
                self.rod_c)
        self._table = np.stack(cols, axis=-1)                             # (6 legs, 8)
        self.legs_f = [tuple(row) for row in self._table.tolist()]
        # Array mode: a value the six legs share stays a Python float (a scalar operand is
        # cheaper for numpy than a (6,) one; the numbers are the same either way).
        self.legs_a = [tuple(float(c[0]) if (c == c[0]).all() else np.ascontiguousarray(c)
                             for c in cols)]

    def legs(self, single: bool) -> Groups:
        """The leg-constants groups for float mode (``single``) or array mode."""
        return self.legs_f if single else self.legs_a

    def leg_table(self) -> Array:
        """The leg constants as a (6, :data:`LC_SIZE`) array (compiled code)."""
        return self._table.copy()


_DYN_CONSTANTS: 'weakref.WeakKeyDictionary[Platform, Dict[float, _DynConstants]]' = (
    weakref.WeakKeyDictionary())


def _dyn_constants(platform: Platform, g: Optional[float] = None) -> _DynConstants:
    """Memo of derived constants per platform (and gravity override)."""
    per = _DYN_CONSTANTS.get(platform)
    if per is None:
        per = _DYN_CONSTANTS[platform] = {}
    key = platform.gravity_m_s2 if g is None else float(g)
    dc = per.get(key)
    if dc is None:
        dc = per[key] = _DynConstants(platform, key)
    return dc


# ----------------------------------------------------------------------------- helpers

def _flat6(x: Optional[ArrayLike], name: str, n: Optional[int]) -> Tuple[Array, Tuple[int, ...]]:
    """(..., 6) -> (N, 6) with shape and finiteness checks."""
    if x is None:
        if n is None:
            raise InvalidInputError(f'{name}: required.')
        return np.zeros((n, 6)), ()
    a, lead = _as_samples(x, name)
    a = a.reshape(-1, 6)
    if n is not None and a.shape[0] != n:
        raise InvalidInputError(f'{name}: expected {n} samples like pose, got {a.shape[0]}.')
    return a, lead


def _regdir(v0: Scalar, v1: Scalar, v2: Scalar, inv_scale: float, sqrt: Callable,
            tanh: Callable, maximum: Callable) -> Tuple[Scalar, Scalar, Scalar]:
    """``v/|v| tanh(|v|/scale)`` by components (-> ``v/scale`` as ``v -> 0``)."""
    x = maximum(sqrt(v0 * v0 + v1 * v1 + v2 * v2) * inv_scale, 1e-12)
    gain = tanh(x) / x * inv_scale
    return v0 * gain, v1 * gain, v2 * gain


def regularised_sign(x: ArrayLike, scale: float) -> Array:
    """Smooth sign ``tanh(x / scale)`` replacing ``sgn`` in Coulomb friction laws."""
    return np.tanh(np.asarray(x, dtype=float) / scale)


def regularised_direction(v: ArrayLike, scale: float) -> Array:
    """Smooth unit direction ``v/|v| tanh(|v|/scale)`` (-> ``v/scale`` as ``v -> 0``)."""
    v = np.asarray(v, dtype=float)
    return np.stack(_regdir(v[..., 0], v[..., 1], v[..., 2], 1.0 / scale, np.sqrt, np.tanh, np.maximum),
                    axis=-1)


def _solve(A: Array, b: Array, what: str) -> Array:
    """``A x = b``: A (6, 6) with b (6,) or (6, k), or batched A (..., 6, 6), b (..., 6).

    numpy's LAPACK only: scipy's brings a second OpenBLAS thread pool, and the two
    pools' spinning threads made 6x6 solves take milliseconds on a loaded 2-core
    machine (docs/PERFORMANCE.md).
    """
    try:
        if A.ndim == 2:
            return np.linalg.solve(A, b)
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        raise SingularConfigurationError(
            f'{what}: the 6x6 system is singular at this configuration.') from None


def _solve_columns(A: Array, B: Array, what: str) -> Array:
    """Batched ``A X = B`` with several right-hand sides, A (N, 6, 6), B (N, 6, k)."""
    try:
        return np.linalg.solve(A, B)
    except np.linalg.LinAlgError:
        raise SingularConfigurationError(
            f'{what}: the 6x6 system is singular at this configuration.') from None


def _axisym_apply(n: Array, transverse: Any, axial: Any, x: Array) -> Array:
    """``I x`` for an axisymmetric inertia about axis ``n``: ``I_t x + (I_a - I_t)(n.x) n``.

    ``transverse``, ``axial``: floats, or per-leg (6, 1) arrays against ``(..., 6, 3)``.
    """
    return transverse * x + (axial - transverse) * _dot(n, x)[..., None] * n


def _is_float(level: Groups) -> bool:
    """Float mode (one group per leg) rather than array mode (one group for all legs)."""
    return len(level) != 1


def _stack_legs(level: Groups) -> Array:
    """Per-leg tuples -> array (..., 6 legs, K): (6, K) in float mode, (N, 6, K) in array mode."""
    if _is_float(level):
        k = len(level[0])
        return np.fromiter(_chain(level), float, len(level) * k).reshape(len(level), k)
    return np.stack(level[0], axis=-1)


# --------------------------------------------------------------------- platform wrench

def _platform_kernel(R: Sequence[Scalar], w0: Scalar, w1: Scalar, w2: Scalar,
                     dc: _DynConstants, accel: Optional[Sequence[Scalar]] = None) -> Any:
    """Top assembly: ``W = M_p accel + h_p``, the wrench ``(f, m_p)`` the legs apply.

    With ``c = R c^p``, ``I_c = R I_c^p R^T``, ``[c]x`` the cross-product matrix:

    ``M_p = [[m E, -m [c]x], [m [c]x, J]]``, ``J = I_c + m (|c|^2 E - c c^T)``
    (the inertia about ``p``), ``h_p = [f_0; w x I_c w + c x f_0]``,
    ``f_0 = m w x (w x c) + m g e_z``. This is eqs 28, 30 generalised to a CoM
    offset: ``f = m (a_c + g e_z)``, ``a_c = a + wd x c + w x (w x c)``,
    ``m_p = I_c wd + w x I_c w + c x f``.

    Returns ``(M_p, h_p)`` as nested tuples (rows), or ``W`` (6 components) when
    ``accel`` is given (the product uses the block structure above).
    """
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = R
    cp0, cp1, cp2 = dc.com
    I00, I01, I02, I10, I11, I12, I20, I21, I22 = dc.inertia
    m = dc.mass
    c0 = R00 * cp0 + R01 * cp1 + R02 * cp2
    c1 = R10 * cp0 + R11 * cp1 + R12 * cp2
    c2 = R20 * cp0 + R21 * cp1 + R22 * cp2
    A00 = R00 * I00 + R01 * I10 + R02 * I20                    # A = R I_c^p
    A01 = R00 * I01 + R01 * I11 + R02 * I21
    A02 = R00 * I02 + R01 * I12 + R02 * I22
    A10 = R10 * I00 + R11 * I10 + R12 * I20
    A11 = R10 * I01 + R11 * I11 + R12 * I21
    A12 = R10 * I02 + R11 * I12 + R12 * I22
    A20 = R20 * I00 + R21 * I10 + R22 * I20
    A21 = R20 * I01 + R21 * I11 + R22 * I21
    A22 = R20 * I02 + R21 * I12 + R22 * I22
    C00 = A00 * R00 + A01 * R01 + A02 * R02                    # I_c = A R^T (symmetric)
    C01 = A00 * R10 + A01 * R11 + A02 * R12
    C02 = A00 * R20 + A01 * R21 + A02 * R22
    C11 = A10 * R10 + A11 * R11 + A12 * R12
    C12 = A10 * R20 + A11 * R21 + A12 * R22
    C22 = A20 * R20 + A21 * R21 + A22 * R22
    # bias: f_0 = m w x (w x c) + m g e_z, moment w x I_c w + c x f_0
    e0 = w1 * c2 - w2 * c1
    e1 = w2 * c0 - w0 * c2
    e2 = w0 * c1 - w1 * c0
    f0 = m * (w1 * e2 - w2 * e1)
    f1 = m * (w2 * e0 - w0 * e2)
    f2 = m * (w0 * e1 - w1 * e0) + m * dc.g
    i0 = C00 * w0 + C01 * w1 + C02 * w2
    i1 = C01 * w0 + C11 * w1 + C12 * w2
    i2 = C02 * w0 + C12 * w1 + C22 * w2
    h = (f0, f1, f2,
         w1 * i2 - w2 * i1 + c1 * f2 - c2 * f1,
         w2 * i0 - w0 * i2 + c2 * f0 - c0 * f2,
         w0 * i1 - w1 * i0 + c0 * f1 - c1 * f0)
    cc = c0 * c0 + c1 * c1 + c2 * c2
    J00 = C00 + m * (cc - c0 * c0)
    J11 = C11 + m * (cc - c1 * c1)
    J22 = C22 + m * (cc - c2 * c2)
    J01 = C01 - m * c0 * c1
    J02 = C02 - m * c0 * c2
    J12 = C12 - m * c1 * c2
    mc0, mc1, mc2 = m * c0, m * c1, m * c2
    if accel is None:
        M = ((m, _Z, _Z, _Z, mc2, -mc1),
             (_Z, m, _Z, -mc2, _Z, mc0),
             (_Z, _Z, m, mc1, -mc0, _Z),
             (_Z, -mc2, mc1, J00, J01, J02),
             (mc2, _Z, -mc0, J01, J11, J12),
             (-mc1, mc0, _Z, J02, J12, J22))
        return M, h
    a0, a1, a2, b0, b1, b2 = accel
    return (m * a0 + mc2 * b1 - mc1 * b2 + h[0],
            m * a1 + mc0 * b2 - mc2 * b0 + h[1],
            m * a2 + mc1 * b0 - mc0 * b1 + h[2],
            mc1 * a2 - mc2 * a1 + J00 * b0 + J01 * b1 + J02 * b2 + h[3],
            mc2 * a0 - mc0 * a2 + J01 * b0 + J11 * b1 + J12 * b2 + h[4],
            mc0 * a1 - mc1 * a0 + J02 * b0 + J12 * b1 + J22 * b2 + h[5])


def _platform_matrix(M: Sequence[Sequence[Scalar]], h: Sequence[Scalar]) -> Tuple[Array, Array]:
    """Nested ``(M_p, h_p)`` of :func:`_platform_kernel` -> arrays (6, 6), (6,) or batched."""
    if isinstance(h[3], float):
        return np.array(M), np.array(h)
    n = np.shape(h[3])[0]
    Mo = np.zeros((n, 6, 6))
    for i, row in enumerate(M):
        for j, e in enumerate(row):
            if e is not _Z:
                Mo[:, i, j] = e[:, 0] if np.ndim(e) == 2 else e
    return Mo, np.concatenate(h, axis=-1)


def _wrench_array(W: Sequence[Scalar]) -> Array:
    """Six components (floats or (N, 1) columns) -> (6,) or (N, 6)."""
    if isinstance(W[0], float):
        return np.array(W)
    return np.concatenate(W, axis=-1)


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
    P, lead = _as_samples(pose, 'pose')
    V = _as_samples(twist, 'twist', P)[0]
    A = _as_samples(accel, 'accel', P)[0]
    dc = _dyn_constants(platform)
    R = _rotation_parts(P)
    v = _sample_parts(V)
    W = _platform_kernel(R, v[3], v[4], v[5], dc, _sample_parts(A))
    return _wrench_array(W).reshape(lead + (6,))


# ---------------------------------------------------------------------------- results

@dataclass(frozen=True, eq=False)
class ForceBreakdown:
    """Axial leg forces and their parts; leading shape ``S`` as the input pose.

    Attributes
    ----------
    model : str
        One of :data:`MODELS`.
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


# --------------------------------------------------------------------------- enhanced

def _enhanced_kernel(pose: Groups, vel: Groups, acc: Groups, w0: Scalar, w1: Scalar,
                     w2: Scalar, dc: _DynConstants, legc: Groups, paper: bool,
                     signs: Optional[Sequence[Tuple[Any, Any]]], dirs: Groups) -> Groups:
    """:func:`_enhanced_leg` of every group; ``signs``: per group ``(s_b, s_t)``, or None
    for all compressive (``+1``)."""
    if signs is None:
        return [_enhanced_leg(pg, vg, ag, w0, w1, w2, dc, lc, paper, 1.0, 1.0, dg)
                for pg, vg, ag, dg, lc in zip(pose, vel, acc, dirs, legc)]
    return [_enhanced_leg(pg, vg, ag, w0, w1, w2, dc, lc, paper, sg[0], sg[1], dg)
            for pg, vg, ag, sg, dg, lc in zip(pose, vel, acc, signs, dirs, legc)]


def _enhanced_leg(pg: Sequence[Scalar], vg: Sequence[Scalar], ag: Sequence[Scalar],
                  w0: Scalar, w1: Scalar, w2: Scalar, dc: Any, lc: Sequence[Scalar],
                  paper: bool, s_b: Scalar, s_t: Scalar, dg: Sequence[Scalar]
                  ) -> Tuple[Scalar, ...]:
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
    ``omega_leg - w`` (:func:`_dirs_leg`). ``lc``: the leg constants
    (``LC_*``: ``m^l``, ``m^u``, ``c^Sl``, ``c^Ul``, ``I_B``, ``m^l (l^l/2) g``); ``dc``
    the platform-wide ones (``g``, ``l^l``, ``l^u``, ``any_friction``).

    Returns per group ``col_f, col_m, f_0, m_0`` (3 each), then the
    friction-free ``n, r x n, f_0, m_0`` (3 each), ``N_B - s_b F`` and ``B^u . n``.
    """
    g, hu, hl, l_u = dc.g, 0.5 * dc.l_u, 0.5 * dc.l_l, dc.l_u
    # One branch for all legs: a leg without friction gets zero friction terms.
    friction = dc.any_friction
    m_l, m_u, cs, cu, k, crod = lc[0], lc[1], lc[4], lc[5], lc[6], lc[7]
    r0, r1, r2, l, il, n0, n1, n2 = pg[0], pg[1], pg[2], pg[6], pg[7], pg[8], pg[9], pg[10]
    nd0, nd1, nd2 = vg[7], vg[8], vg[9]
    at0, at1, at2, ndd0, ndd1, ndd2 = ag[0], ag[1], ag[2], ag[4], ag[5], ag[6]
    X0, X1, X2 = k * ndd0, k * ndd1, k * ndd2 + crod
    b0 = m_u * (at0 - hu * ndd0)
    b1 = m_u * (at1 - hu * ndd1)
    b2 = m_u * (at2 - hu * ndd2 + g)
    bua = b0 * n0 + b1 * n1 + b2 * n2
    lax = m_l * (g * n2 - hl * (nd0 * nd0 + nd1 * nd1 + nd2 * nd2))
    if paper:
        inv = 1.0 / (l - l_u)
        d0, d1, d2 = b0, b1, b2
    else:
        arm = l - hu
        X0, X1, X2 = X0 + arm * b0, X1 + arm * b1, X2 + arm * b2
        inv = il
        d0, d1, d2 = bua * n0, bua * n1, bua * n2
    Xn = X0 * n0 + X1 * n1 + X2 * n2
    g0 = (Xn * n0 - X0) * inv - d0                       # friction-free f_0
    g1 = (Xn * n1 - X1) * inv - d1
    g2 = (Xn * n2 - X2) * inv - d2
    rn0, rn1, rn2 = r1 * n2 - r2 * n1, r2 * n0 - r0 * n2, r0 * n1 - r1 * n0
    gm0, gm1, gm2 = r1 * g2 - r2 * g1, r2 * g0 - r0 * g2, r0 * g1 - r1 * g0
    if not friction:
        return (n0, n1, n2, rn0, rn1, rn2, g0, g1, g2, gm0, gm1, gm2,
                n0, n1, n2, rn0, rn1, rn2, g0, g1, g2, gm0, gm1, gm2, lax, bua)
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
            r0 * f1 - r1 * f0 - bua * tm2,
            n0, n1, n2, rn0, rn1, rn2, g0, g1, g2, gm0, gm1, gm2, lax, bua)


def _enhanced_solve(pose: Groups, vel: Groups, acc: Groups, w: Sequence[Scalar], W: Array,
                    dc: _DynConstants, paper: bool) -> Tuple[Array, ...]:
    """Solve eqs 28 + 30 for F; returns (F, F without friction, F rigid, N_T, passes).

    Friction magnitude is ``c |N|``; the paper's linear form ``c N`` holds while
    the load is compressive, so the system is re-solved with the sign pattern
    found until it is stable (D-E7).
    """
    ops = _FLOAT if _is_float(pose) else _ARRAY
    friction = dc.any_friction
    legc = dc.legs(ops is _FLOAT)
    dirs = _dirs_kernel(vel, w[0], w[1], w[2], dc.inv_reg, ops)
    legs = _enhanced_kernel(pose, vel, acc, w[0], w[1], w[2], dc, legc, paper, None, dirs)
    what = 'enhanced inverse dynamics (eqs 28, 30)'
    if ops is _FLOAT:
        L = _stack_legs(legs)                                # (6 legs, 26)
        S = L.sum(axis=0)                                    # sums over the legs
        lax, bua = L[:, 24], L[:, 25]
        B = np.empty((6, 3))
        B[:, 0] = W
        np.subtract(W, S[18:24], out=B[:, 1])
        np.subtract(W, S[6:12], out=B[:, 2])
        X = _solve(L[:, 12:18].T, B[:, :2], what)
        F_rigid, F_nf = X[:, 0], X[:, 1]
        F = _solve(L[:, 0:6].T, B[:, 2], what) if friction else F_nf
        compressive = friction and min(F.tolist()) >= max(
            max((-L[:, 24]).tolist()), max(L[:, 25].tolist()))
    else:
        g = legs[0]                                          # arrays (N, 6 legs)
        lax, bua = g[24], g[25]
        JT = np.stack(g[12:18], axis=-2)                     # (N, 6 equations, 6 legs)
        B = np.empty(W.shape + (2,))
        B[..., 0] = W
        B[..., 1] = W - np.stack([x.sum(axis=-1) for x in g[18:24]], axis=-1)
        X = _solve_columns(JT, B, what)
        F_rigid, F_nf = X[..., 0], X[..., 1]
        if friction:
            F = _solve(np.stack(g[0:6], axis=-2),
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
            signs = (list(zip(s_b.tolist(), s_t.tolist())) if ops is _FLOAT
                     else [(s_b, s_t)])
            L = _stack_legs(_enhanced_kernel(pose, vel, acc, w[0], w[1], w[2], dc, legc,
                                             paper, signs, dirs))
            F = _solve(np.swapaxes(L[..., 0:6], -1, -2), W - L[..., 6:12].sum(axis=-2), what)
            passes += 1
    return F, F_nf, F_rigid, F - bua, passes


# ------------------------------------------------------------------------------ exact
#
# Per-leg data of the exact model travels as *groups* like the kinematics levels
# (six per-leg tuples of floats for one sample, one tuple of arrays otherwise):
#   accelerations: a_lower(0-2), a_upper(3-5), alpha_leg(6-8)
#   loads:         f_lower(0-2), f_upper(3-5), tau(6-8)   (f = m (a + g e_z),
#                  tau = I alpha + w x I w)
#   reactions:     f_base(0-2) on the leg at B, f_top(3-5) of the platform on the leg at T
#   torques:       tau_S(0-2), tau_U(3-5) friction torques on the leg at B and T
#   directions:    dir(w_leg)(0-2), dir(w_leg - w_p)(3-5)

# Unit twist k as (6 twists, 6 legs) grids: component k is 1 in row k.
_UNIT_TWIST_GRID = tuple(np.repeat(np.eye(6)[:, k:k + 1], 6, axis=1) for k in range(6))


def _rest_accels_leg(ag: Sequence[Scalar], gg: Sequence[Scalar], d_l: float,
                     d_u: float) -> Tuple[Scalar, ...]:
    """Body accelerations at zero platform acceleration: lower CoM ``d_l n''``, upper
    CoM ``a_T - d_u n''``, leg ``omega_leg'`` (velocity-product terms), one group."""
    at0, at1, at2, dd0, dd1, dd2 = ag[0], ag[1], ag[2], ag[4], ag[5], ag[6]
    return (d_l * dd0, d_l * dd1, d_l * dd2,
            at0 - d_u * dd0, at1 - d_u * dd1, at2 - d_u * dd2, gg[1], gg[2], gg[3])


def _rest_accels_kernel(pose: Groups, acc: Groups, ang: Groups, d_l: float,
                        d_u: float) -> Groups:
    """:func:`_rest_accels_leg` of every group."""
    return [_rest_accels_leg(ag, gg, d_l, d_u) for ag, gg in zip(acc, ang)]


def _accel_sum_leg(ac: Sequence[Scalar], dd: Sequence[Scalar]) -> Tuple[Scalar, ...]:
    """Body accelerations (9) at rest plus the part ``dd`` due to the platform acceleration."""
    return (ac[0] + dd[0], ac[1] + dd[1], ac[2] + dd[2], ac[3] + dd[3], ac[4] + dd[4],
            ac[5] + dd[5], ac[6] + dd[6], ac[7] + dd[7], ac[8] + dd[8])


def _loads_leg(pg: Sequence[Scalar], vg: Sequence[Scalar], ac: Sequence[Scalar],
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


def _loads_kernel(pose: Groups, vel: Groups, accs: Groups, delta: Optional[Groups],
                  legc: Groups, g: float) -> Groups:
    """:func:`_loads_leg` of every group for accelerations ``accs`` (+ ``delta``, the
    part due to ``u'``, :func:`_accel_sum_leg`)."""
    if delta is None:
        return [_loads_leg(pg, vg, ac, lc, g) for pg, vg, ac, lc in zip(pose, vel, accs, legc)]
    return [_loads_leg(pg, vg, _accel_sum_leg(ac, dd), lc, g)
            for pg, vg, ac, dd, lc in zip(pose, vel, accs, delta, legc)]


def _reactions_leg(pg: Sequence[Scalar], ld: Sequence[Scalar], F: Scalar,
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
    l, il, n0, n1, n2 = pg[6], pg[7], pg[8], pg[9], pg[10]
    m0, m1, m2, isg = pg[17], pg[18], pg[19], pg[20]
    fl0, fl1, fl2, fu0, fu1, fu2, t0, t1, t2 = (ld[0], ld[1], ld[2], ld[3], ld[4], ld[5],
                                                ld[6], ld[7], ld[8])
    lu = l - d_u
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


def _reactions_kernel(pose: Groups, loads: Groups, forces: Sequence[Scalar],
                      torques: Optional[Groups], d_l: float, d_u: float) -> Groups:
    """:func:`_reactions_leg` of every group (``forces``: per group ``F``)."""
    if torques is None:
        return [_reactions_leg(pg, ld, F, None, d_l, d_u)
                for pg, ld, F in zip(pose, loads, forces)]
    return [_reactions_leg(pg, ld, F, tq, d_l, d_u)
            for pg, ld, F, tq in zip(pose, loads, forces, torques)]


def _friction_leg(rg: Sequence[Scalar], dg: Sequence[Scalar], c_s: Scalar, c_u: Scalar,
                  sqrt: Any) -> Tuple[Scalar, ...]:
    """Joint friction torques on the leg at ``B`` and ``T``, one group.

    ``tau_S = -c^Sl |f_B| dir(w_leg)``, ``tau_U = -c^Ul |f_T| dir(w_leg - w_p)``.
    """
    b0, b1, b2, t0, t1, t2 = rg[0], rg[1], rg[2], rg[3], rg[4], rg[5]
    kb = -c_s * sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    kt = -c_u * sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    return (kb * dg[0], kb * dg[1], kb * dg[2], kt * dg[3], kt * dg[4], kt * dg[5])


def _friction_kernel(reactions: Groups, dirs: Groups, legc: Groups, sqrt: Any) -> Groups:
    """:func:`_friction_leg` of every group (per-leg ``c^Sl``, ``c^Ul`` from ``legc``:
    ``LC_C_S``, ``LC_C_U``)."""
    return [_friction_leg(rg, dg, lc[4], lc[5], sqrt)
            for rg, dg, lc in zip(reactions, dirs, legc)]


def _dirs_leg(vg: Sequence[Scalar], w0: Scalar, w1: Scalar, w2: Scalar, inv_reg: float,
              sqrt: Callable, tanh: Callable, maximum: Callable, regdir: Callable
              ) -> Tuple[Scalar, ...]:
    """Regularised directions of ``w_leg`` (spherical joint) and ``w_leg - w_p`` (U-joint).

    ``regdir`` is :func:`_regdir` (compiled code passes its compiled copy).
    """
    wl0, wl1, wl2 = vg[11], vg[12], vg[13]
    return (regdir(wl0, wl1, wl2, inv_reg, sqrt, tanh, maximum)
            + regdir(wl0 - w0, wl1 - w1, wl2 - w2, inv_reg, sqrt, tanh, maximum))


def _dirs_kernel(vel: Groups, w0: Scalar, w1: Scalar, w2: Scalar, inv_reg: float,
                 ops: _Ops) -> Groups:
    """:func:`_dirs_leg` of every group."""
    return [_dirs_leg(vg, w0, w1, w2, inv_reg, ops.sqrt, ops.tanh, ops.maximum, _regdir)
            for vg in vel]


def _component_major(groups: Groups, k0: int, k1: int) -> Array:
    """Entries ``k0:k1`` of every leg as (..., (k1 - k0) * 6), index ``6 c + leg``."""
    if _is_float(groups):
        k = k1 - k0
        return np.fromiter(_chain(g[k0:k1] for g in groups), float,
                           k * len(groups)).reshape(len(groups), k).T.ravel()
    return np.concatenate(groups[0][k0:k1], axis=-1)


def _split_legs(x: Array, single: bool, k: int) -> Groups:
    """(..., 6 k) component-major -> groups of k entries per leg."""
    if single:
        return x.reshape(k, 6).T.tolist()
    return [tuple(x[..., 6 * c:6 * c + 6] for c in range(k))]


def _leg_values(groups: Groups, k: int) -> Array:
    """Entry ``k`` of every leg as an array (6,) or (..., 6)."""
    return np.array([g[k] for g in groups]) if _is_float(groups) else groups[0][k]


def _per_leg(x: Array, single: bool) -> Sequence[Scalar]:
    """Per-leg values (…, 6) as one entry per group."""
    return x.tolist() if single else [x]


class _ExactState:
    """State-dependent terms of the exact model (one sample, or a batch of ``N``).

    ``...`` below is ``()`` for one sample and ``(N,)`` for a batch.

    Attributes
    ----------
    single : bool
        One sample: the groups hold per-leg floats.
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
    ldot, lddot0, l : ndarray (..., 6)
        ``l'``, ``l''`` at zero platform acceleration, ``l``.
    """

    __slots__ = ('dc', 'single', 'pose', 'vel', 'acc', 'ang', 'Y', 'Ysp', 'Jt', 'M_p', 'h_p',
                 'M_l', 'h_l', 'acc0', 'loads0', 'dirs', 'ldot', 'lddot0', 'l')

    @property
    def M(self) -> Array:
        return self.M_p + self.M_l

    @property
    def h(self) -> Array:
        return self.h_p + self.h_l


def _exact_state(platform: Platform, P: Array, V: Array,
                 g: Optional[float] = None) -> _ExactState:
    """Build :class:`_ExactState` for pose/twist (6,) or (N, 6).

    Notes
    -----
    Partial velocities come from the velocity kernel evaluated at the six unit
    twists (velocity kinematics are exactly linear in the twist), so no
    velocity equation is re-derived here. Body CoM velocities: lower
    ``v = d_l n'``, upper ``v = v_T - d_u n'`` (CoM at ``d_u`` below ``T``).
    ``M_l = sum_b m_b J_vb^T J_vb + J_w^T I J_w`` with ``I = I_t E + (I_a - I_t) n n^T``
    (lower + upper), ``h_l`` the Kane terms at zero platform acceleration.
    """
    kc, dc = _kin_constants(platform), _dyn_constants(platform, g)
    st = _ExactState()
    st.dc = dc
    single = st.single = P.ndim == 1
    d_l, d_u = dc.d_l, dc.d_u
    if single:
        R, pose = _pose_float(kc, P)
        vel = _velocity_kernel(pose, *V.tolist())
        w = V[3:].tolist()
        # The six unit twists on (6 twists, 6 legs) arrays of equal shape (cheaper
        # than broadcasting (6, 1) against (6,) in every operation).
        B = np.empty((21, 6, 6))
        B[...] = _stack_legs(pose).T[:, None, :]
        vel6 = _velocity_kernel([tuple(B)], *_UNIT_TWIST_GRID)[0]
    else:
        R, pose = _pose_array(kc, P)
        U = np.empty(P.shape[:-1] + (7, 6))
        U[..., 0, :] = V
        U[..., 1:, :] = np.eye(6)
        vel7 = _velocity_kernel([tuple(a[:, None, :] for a in pose[0])],
                                *(U[..., k:k + 1] for k in range(6)))[0]   # (N, 7, 6)
        vel = [tuple(a[:, 0, :] for a in vel7)]
        vel6 = tuple(a[:, 1:, :] for a in vel7)
        w = _sample_parts(V)[3:]
    nd, vt, wl = vel6[7:10], vel6[3:6], vel6[11:14]
    Y = np.concatenate([d_l * nd[0], d_l * nd[1], d_l * nd[2],
                        vt[0] - d_u * nd[0], vt[1] - d_u * nd[1], vt[2] - d_u * nd[2],
                        wl[0], wl[1], wl[2]], axis=-1)                # (..., 6, 54)
    Ysp, Jt = vel6[10], vel6[6]
    acc = _accel_kernel(pose, vel, *w, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ang = _angular_kernel(pose, vel, acc, *w, 0.0, 0.0, 0.0)
    st.pose, st.vel, st.acc, st.ang = pose, vel, acc, ang
    st.Y, st.Ysp, st.Jt = Y, Ysp, Jt
    da = dc.da_uniform
    if single:
        st.M_l = np.dot(Y * dc.weights, Y.T) + (
            da * np.dot(Ysp, Ysp.T) if da is not None else np.dot(Ysp * dc.da, Ysp.T))
    else:
        YspT = np.swapaxes(Ysp, -1, -2)
        st.M_l = (np.matmul(Y * dc.weights, np.swapaxes(Y, -1, -2))
                  + (da * np.matmul(Ysp, YspT) if da is not None
                     else np.matmul(Ysp * dc.da, YspT)))
    st.acc0 = _rest_accels_kernel(pose, acc, ang, d_l, d_u)
    st.loads0 = _loads_kernel(pose, vel, st.acc0, None, dc.legs(single), dc.g)
    G = _component_major(st.loads0, 0, 9)
    st.h_l = np.dot(Y, G) if single else np.matmul(Y, G[..., None])[..., 0]
    Mp, hp = _platform_kernel(R, w[0], w[1], w[2], dc)
    st.M_p, st.h_p = _platform_matrix(Mp, hp)
    st.dirs = _dirs_kernel(vel, *w, dc.inv_reg, _FLOAT if single else _ARRAY)
    st.ldot, st.lddot0, st.l = _leg_values(vel, 6), _leg_values(acc, 3), _leg_values(pose, 6)
    return st


def _deltas(st: Any, accel: Array) -> Groups:
    """Body accelerations due to the platform acceleration, ``J_b accel``, as groups."""
    if accel.ndim == 1:
        return _split_legs(np.dot(accel, st.Y), True, 9)
    return _split_legs(np.matmul(accel[..., None, :], st.Y)[..., 0, :], False, 9)


def _loads_at(st: Any, accel: Array) -> Groups:
    """Body loads (lower + upper inertia) at platform acceleration ``accel`` (..., 6)."""
    dc = st.dc
    return _loads_kernel(st.pose, st.vel, st.acc0, _deltas(st, accel), dc.legs(st.single),
                         dc.g)


def _friction_q(st: Any, torques: Groups) -> Array:
    """Generalised friction force ``J_w^T (tau_S + tau_U) - [0; sum tau_U]`` (applied)."""
    if _is_float(torques):
        T = np.array([g[c] + g[3 + c] for c in range(3) for g in torques])
        q = np.dot(st.Y[:, 36:54], T)
        q[3] -= sum(g[3] for g in torques)
        q[4] -= sum(g[4] for g in torques)
        q[5] -= sum(g[5] for g in torques)
        return q
    t = torques[0]
    T = np.concatenate([t[0] + t[3], t[1] + t[4], t[2] + t[5]], axis=-1)
    q = np.matmul(st.Y[..., 36:54], T[..., None])[..., 0]
    q[..., 3] -= t[3].sum(axis=-1)
    q[..., 4] -= t[4].sum(axis=-1)
    q[..., 5] -= t[5].sum(axis=-1)
    return q


def _friction_pass(st: Any, loads: Groups, F: Array, torques: Optional[Groups]
                   ) -> Tuple[Groups, Groups, Array]:
    """Reactions for axial forces ``F`` and friction torques, the new torques and ``Q_fric``."""
    dc = st.dc
    single = _is_float(loads)
    reactions = _reactions_kernel(st.pose, loads, _per_leg(F, single), torques, dc.d_l, dc.d_u)
    new = _friction_kernel(reactions, st.dirs, dc.legs(single),
                           math.sqrt if single else np.sqrt)
    return reactions, new, _friction_q(st, new)


def _matvec(M: Array, x: Array) -> Array:
    return np.dot(M, x) if M.ndim == 2 else np.matmul(M, x[..., None])[..., 0]


def _exact_solve(st: _ExactState, accel: Array, friction: bool = True) -> Dict[str, Any]:
    """Exact inverse dynamics at platform acceleration (..., 6) with the friction fixed point."""
    dc = st.dc
    Jt = st.Jt
    what = 'exact inverse dynamics (J_l^T F = Q)'
    q_p = _matvec(st.M_p, accel) + st.h_p
    q_l = _matvec(st.M_l, accel) + st.h_l
    def solve(b: Array) -> Array:
        return _solve(Jt, b, what)
    if Jt.ndim == 2:
        f_plat, f_legs = solve(np.stack([q_p, q_l], axis=-1)).T
    else:
        f_plat, f_legs = solve(q_p), solve(q_l)
    F_nf = f_plat + f_legs
    F = F_nf
    loads = _loads_at(st, accel)
    torques = None
    iterations = 0
    if friction and dc.any_friction:
        for iterations in range(1, FRICTION_MAX_ITERATIONS + 1):
            _, torques, q_f = _friction_pass(st, loads, F, torques)
            F_new = F_nf - solve(q_f)
            change = np.max(np.abs(F_new - F))
            F = F_new
            if change <= FRICTION_RTOL * np.max(np.abs(F)) + FRICTION_ATOL_N:
                break
        else:
            raise ConvergenceError(
                f'exact inverse dynamics: friction fixed point did not converge in '
                f'{FRICTION_MAX_ITERATIONS} iterations (last change {change:.3g} N).')
    reactions = _reactions_kernel(st.pose, loads, _per_leg(F, st.single), torques,
                                  dc.d_l, dc.d_u)
    R = _stack_legs(reactions)                                      # (..., 6, 6)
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
    P, _ = _flat6(pose, 'pose', None)
    V, _ = _flat6(twist, 'twist', P.shape[0])
    st = _exact_state(platform, P, V)
    N = P.shape[0]

    def partial(k: int) -> Array:          # Y block k (N, 6 twists, 18) -> (N, 6 legs, 3, 6)
        return st.Y[..., 18 * k:18 * k + 18].reshape(N, 6, 3, 6).transpose(0, 3, 2, 1)

    a0 = st.acc0[0]
    return ExactTerms(
        kin=inverse_kinematics(platform, P, V), leg_jacobian=np.swapaxes(st.Jt, -1, -2),
        jv_lower=partial(0), jv_upper=partial(1), jw_leg=partial(2),
        a_lower0=np.stack(a0[0:3], axis=-1), a_upper0=np.stack(a0[3:6], axis=-1),
        alpha0=np.stack(a0[6:9], axis=-1), lddot0=st.lddot0, state=st)


def _state_of(platform: Platform, terms: ExactTerms, g: Optional[float]) -> _ExactState:
    st = terms.state
    if st is None or (g is not None and float(g) != st.dc.g):
        st = _exact_state(platform, np.asarray(terms.kin.pose).reshape(-1, 6),
                          np.asarray(terms.kin.twist).reshape(-1, 6), g)
    return st


class _SubState:
    """An :class:`_ExactState` (batch N) broadcast over K accelerations per sample."""

    def __init__(self, st: _ExactState) -> None:
        def up(groups: Groups) -> Groups:
            return [tuple(a[:, None] for a in groups[0])]
        self.dc = st.dc
        self.single = False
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
    (:func:`_exact_state`); the plant uses the same ``M`` and ``h``.
    """
    st = _state_of(platform, terms, gravity_m_s2)
    acc = np.asarray(accel, dtype=float)
    q_p = np.einsum('nij,nkj->nki', st.M_p, acc) + st.h_p[:, None]
    q_l = np.einsum('nij,nkj->nki', st.M_l, acc) + st.h_l[:, None]
    sub = _SubState(st)
    d = _deltas(sub, acc)[0]
    a = [tuple(x + y for x, y in zip(sub.acc0[0], d))]
    dc = st.dc
    # Each body's own inertia (lower: it_l, upper: it_u) in the LC_* layout
    lower = _loads_kernel(sub.pose, sub.vel, a, None,
                          [(dc.m_l, dc.m_u, dc.it_l, dc.ia_l - dc.it_l)], dc.g)[0]
    upper = _loads_kernel(sub.pose, sub.vel, a, None,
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
    See :func:`_reactions_kernel`.
    """
    st = _state_of(platform, terms, None)
    sub = _SubState(st)

    def comps(a: Array) -> Tuple[Array, ...]:
        a = np.asarray(a, dtype=float)
        return a[..., 0], a[..., 1], a[..., 2]
    tau = np.asarray(bodies['tau_lower'], float) + np.asarray(bodies['tau_upper'], float)
    loads = [comps(bodies['f_lower']) + comps(bodies['f_upper']) + comps(tau)]
    torques = [comps(tau_s) + comps(tau_u)]
    r = _reactions_kernel(sub.pose, loads, [np.asarray(axial_force_n, float)], torques,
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
    torques = _friction_kernel(reactions, sub.dirs, st.dc.legs_a, np.sqrt)
    t = torques[0]
    return (_friction_q(sub, torques), np.stack(t[0:3], axis=-1), np.stack(t[3:6], axis=-1))


# ------------------------------------------------------------------------- interface

def _levels(platform: Platform, P: Array, V: Array, A: Array, motion: bool,
            kin: Optional[LegKinematics] = None, block: Optional[Tuple[int, int]] = None
            ) -> Tuple[Any, Groups, Optional[Groups], Optional[Groups]]:
    """Rotation entries and pose (and velocity, accel) levels for samples ``block``.

    From ``kin`` when given for one sample, else computed directly (floats for one
    sample, arrays for a block of samples): for batches, recomputing a block is
    cheaper than slicing full-batch arrays out of the CPU cache, and the kernels
    and block boundaries are the same, so the numbers are too.
    """
    if kin is not None and P.ndim == 1:
        R, pose = kin.level('rotation'), kin.level('pose')
        if not motion:
            return R, pose, None, None
        return R, pose, kin.level('velocity'), kin.level('accel')
    kc = _kin_constants(platform)
    if P.ndim == 1:
        R, pose = _pose_float(kc, P, motion)
        if not motion:
            return R, pose, None, None
        vel = _velocity_kernel(pose, *V.tolist())
        return R, pose, vel, _accel_kernel(pose, vel, *V[3:].tolist(), *A.tolist())
    i, j = block if block is not None else (0, P.shape[0])
    R, pose = _pose_array(kc, P[i:j], motion)
    if not motion:
        return R, pose, None, None
    v = _sample_parts(V[i:j])
    vel = _velocity_kernel(pose, *v)
    return R, pose, vel, _accel_kernel(pose, vel, *v[3:], *_sample_parts(A[i:j]))


def _inputs_of(kin: LegKinematics, platform: Platform, pose: ArrayLike, twist: ArrayLike,
               accel: ArrayLike) -> Tuple[Array, Array, Array, Tuple[int, ...]]:
    """The checked inputs of ``kin``, after verifying they are ``pose``, ``twist``, ``accel``."""
    if not isinstance(kin, LegKinematics) or kin.platform is not platform:
        raise InvalidInputError('kinematics: must be the LegKinematics of this platform '
                                '(from inverse_kinematics).')
    P, V = kin._P, kin._V
    A = kin._A if kin._A is not None else np.zeros_like(P)
    for name, given, used in (('pose', pose, P), ('twist', twist, V), ('accel', accel, A)):
        x = np.asarray(given, dtype=float)
        if x.size != used.size or x.tobytes() != used.tobytes():
            raise InvalidInputError(f'kinematics: was computed for a different {name} than '
                                    'the one given.')
    return P, V, A, kin._lead


def _id_block(platform: Platform, model: str, P: Array, V: Array, A: Array,
              kin: Optional[LegKinematics], block: Optional[Tuple[int, int]]
              ) -> Tuple[Array, Array, Array, Array, int]:
    """Rigid or enhanced inverse dynamics of one sample or one block of samples.

    Returns ``F``, ``F`` without friction, the rigid ``F``, the top-joint axial
    force and the number of (re-)solves.
    """
    dc = _dyn_constants(platform)
    rigid = model == 'rigid'
    R, pose, vel, acc = _levels(platform, P, V, A, not rigid, kin, block)
    Vb, Ab = (V, A) if block is None else (V[block[0]:block[1]], A[block[0]:block[1]])
    v = _sample_parts(Vb)
    W = _wrench_array(_platform_kernel(R, v[3], v[4], v[5], dc, _sample_parts(Ab)))
    if rigid:
        JT = np.swapaxes(_stack_legs([_jacobian_rows(g) for g in pose]), -1, -2)
        F = _solve(JT, W, 'rigid inverse dynamics (J^T F = W)')
        return F, F, F, F, 0
    return _enhanced_solve(pose, vel, acc, v[3:], W, dc, model == 'enhanced_paper')


def inverse_dynamics(platform: Platform, pose: ArrayLike, twist: ArrayLike, accel: ArrayLike,
                     model: str = 'enhanced', *,
                     kinematics: Optional[LegKinematics] = None) -> ForceBreakdown:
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
    model : {'rigid', 'enhanced', 'enhanced_paper', 'exact'}
        See the module docstring.
    kinematics : LegKinematics, optional
        ``inverse_kinematics(platform, pose, twist, accel)`` already computed by
        the caller (e.g. for the actuator's rates): its levels are reused instead
        of recomputed. It is checked to belong to this platform and these inputs.

    Returns
    -------
    ForceBreakdown
        Forces with leading shape of ``pose``.

    Raises
    ------
    InvalidInputError
        Unknown model (the message lists the valid ones), bad shape, NaN/inf,
        or ``kinematics`` of other inputs.
    SingularConfigurationError
        The leg Jacobian is singular at the pose.
    ConvergenceError
        ``exact``: the friction fixed point did not converge.

    Notes
    -----
    ``rigid``: ``J^T F = W`` (eqs 28, 30 without leg terms). ``enhanced``,
    ``enhanced_paper``: eqs 25-31 as interpreted in docs/MODEL.md
    (:func:`_enhanced_kernel`). ``exact``: Kane's equations
    ``J_l^T F = Q_inertia - Q_friction``.
    """
    if model not in MODELS:
        raise InvalidInputError(f'model: unknown model {model!r}; valid models are '
                                f'{", ".join(repr(m) for m in MODELS)}.')
    if kinematics is not None:
        P, V, A, lead = _inputs_of(kinematics, platform, pose, twist, accel)
    else:
        P, lead = _as_samples(pose, 'pose')
        V = _as_samples(twist, 'twist', P)[0]
        A = _as_samples(accel, 'accel', P)[0]
    single = P.ndim == 1

    def sh(a: Array) -> Array:
        return a if single else a.reshape(lead + a.shape[1:])

    if model == 'exact':
        res = _blocked_exact(platform, P, V, A)
        return ForceBreakdown(
            model=model, axial_force_n=sh(res['F']), platform_n=sh(res['platform']),
            legs_n=sh(res['legs']), friction_n=sh(res['friction']),
            top_joint_axial_force_n=sh(res['top_axial']),
            top_joint_force_on_platform_n=sh(-res['f_top']),
            base_joint_force_on_leg_n=sh(res['f_base']),
            friction_iterations=int(res['iterations']))

    if single:
        F, F_nf, F_r, top, passes = _id_block(platform, model, P, V, A, kinematics, None)
    else:
        N = P.shape[0]
        parts = [_id_block(platform, model, P, V, A, kinematics, (i, min(i + CHUNK_SAMPLES, N)))
                 for i in range(0, N, CHUNK_SAMPLES)]
        if parts:
            F, F_nf, F_r, top = (np.concatenate([q[k] for q in parts]) for k in range(4))
        else:
            F = F_nf = F_r = top = np.zeros((0, 6))
        passes = max((q[4] for q in parts), default=0)
    return ForceBreakdown(model=model, axial_force_n=sh(F), platform_n=sh(F_r),
                          legs_n=sh(F_nf - F_r), friction_n=sh(F - F_nf),
                          top_joint_axial_force_n=sh(top),
                          top_joint_force_on_platform_n=None, base_joint_force_on_leg_n=None,
                          friction_iterations=int(passes))


def _blocked_exact(platform: Platform, P: Array, V: Array, A: Array) -> Dict[str, Any]:
    """Exact inverse dynamics for (6,) or (N, 6) inputs, in sample blocks."""
    if P.ndim == 1:
        return _exact_solve(_exact_state(platform, P, V), A)
    N = P.shape[0]
    parts = [_exact_solve(_exact_state(platform, P[i:i + CHUNK_SAMPLES], V[i:i + CHUNK_SAMPLES]),
                          A[i:i + CHUNK_SAMPLES]) for i in range(0, N, CHUNK_SAMPLES)]
    if not parts:
        z = np.zeros((0, 6))
        return {'F': z, 'platform': z, 'legs': z, 'friction': z, 'top_axial': z,
                'f_base': np.zeros((0, 6, 3)), 'f_top': np.zeros((0, 6, 3)), 'iterations': 0}
    out = {k: np.concatenate([q[k] for q in parts]) for k in parts[0] if k != 'iterations'}
    out['iterations'] = max(q['iterations'] for q in parts)
    return out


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
    lo, up, pl = platform.lower_leg, platform.upper_leg, platform.per_leg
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
    # Per-leg masses and inertias, (6,) against the (N, 6) leg axis
    iw_l = _axisym_apply(n, pl.lower_inertia_transverse_kg_m2[:, None],
                         pl.lower_inertia_axial_kg_m2[:, None], w)
    iw_u = _axisym_apply(n, pl.upper_inertia_transverse_kg_m2[:, None],
                         pl.upper_inertia_axial_kg_m2[:, None], w)
    m_l, m_u = pl.lower_mass_kg, pl.upper_mass_kg
    ke = ke + (0.5 * m_l * _dot(v_l, v_l) + 0.5 * m_u * _dot(v_u, v_u)
               + 0.5 * _dot(w, iw_l + iw_u)).sum(axis=-1)
    pe = pe + (g * (m_l * x_l[..., 2] + m_u * x_u[..., 2])).sum(axis=-1)
    if include_actuator_inertia:
        from .actuator import reflected_inertia_kg  # local: actuator is optional here
        ke = ke + 0.5 * reflected_inertia_kg(platform.actuator) * (
            kin.length_rates_m_s ** 2).sum(axis=-1)
    return (ke + pe).reshape(lead)
