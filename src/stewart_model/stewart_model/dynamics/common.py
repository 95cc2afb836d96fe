"""What the inverse-dynamics models share: leg constants, the top assembly, solves, results.

* :class:`DynConstants` (:func:`dyn_constants`): masses, inertias and friction laws laid out
  for the kernels, once per platform;
* the top assembly's spatial inertia and bias (:func:`platform_kernel`, eqs 28, 30 with a CoM
  offset) and :func:`platform_wrench`;
* the regularised friction directions of the joints (:func:`dirs_leg`, enhanced and exact);
* 6x6 solves through numpy's LAPACK (:func:`solve6_checked`);
* :class:`ForceBreakdown`, the result of :func:`stewart_model.dynamics.inverse_dynamics`.

Kernels are written once, per leg (the ``*_leg`` functions), and run on numpy arrays
(samples, legs) and compiled on floats (:mod:`stewart_model.kernels`); see
docs/PERFORMANCE.md.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional, Sequence, Tuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError, SingularConfigurationError
from ..geometry import Platform
from ..kinematics import (Groups, Ops, Scalar, as_accels, as_batch, as_poses, as_twists,
                          dot3, rotation_parts, sample_parts, unbatch)

__all__ = ['DynConstants', 'dyn_constants', 'ForceBreakdown', 'platform_kernel',
           'platform_world_inertia',
           'platform_matrix', 'platform_wrench', 'wrench_array', 'regdir', 'regularised_sign',
           'regularised_direction', 'dirs_leg', 'dirs_kernel', 'solve6_checked',
           'solve6_columns', 'axisym_apply', 'stack_legs', 'flat6', 'LC_SIZE']

Array = NDArray[np.float64]

_Z = 0.0            # the zero entries of the platform inertia (skipped in products)


# ------------------------------------------------------------------- constants

# Per-leg constants travel as *groups* like the kinematics levels (one tuple of (6,)
# arrays; compiled code passes one leg's row of :meth:`DynConstants.leg_table`), so a kernel
# reads leg i's values where it reads leg i's kinematics. Layout of a leg-constants group:
LC_M_L, LC_M_U, LC_IT, LC_DA, LC_C_S, LC_C_U, LC_ROD_K, LC_ROD_C = range(8)
#: Number of entries of a leg-constants group (the compiled leg table carries them too).
LC_SIZE = 8


class DynConstants:
    """Mass properties and friction laws laid out for the kernels (once per platform).

    Platform-wide scalars (gravity, top assembly, leg lengths and centre-of-mass
    distances, regularisation) are attributes; the per-leg values (masses,
    inertias, friction lengths) are (6,) arrays and, for the kernels, the groups
    ``legs_a`` (one tuple of (6,) arrays, or floats where all legs agree) with the layout
    ``LC_*``; :meth:`leg_table` the same as a (6, :data:`LC_SIZE`) array for compiled code.
    """

    __slots__ = ('g', 'mass', 'com', 'inertia', 'd_l', 'l_l', 'd_u', 'l_u', 'inv_reg',
                 'm_l', 'm_u', 'it_l', 'ia_l', 'it_u', 'ia_u', 'it', 'da', 'c_s', 'c_u',
                 'rod_k', 'rod_c', 'any_friction', 'da_uniform', 'weights',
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
        # Array mode: a value the six legs share stays a Python float (a scalar operand is
        # cheaper for numpy than a (6,) one; the numbers are the same either way).
        self.legs_a = [tuple(float(c[0]) if (c == c[0]).all() else np.ascontiguousarray(c)
                             for c in cols)]

    def leg_table(self) -> Array:
        """Return the leg constants as a (6, :data:`LC_SIZE`) array (compiled code)."""
        return self._table.copy()


_DYN_CONSTANTS: 'weakref.WeakKeyDictionary[Platform, Dict[float, DynConstants]]' = (
    weakref.WeakKeyDictionary())


def dyn_constants(platform: Platform, g: Optional[float] = None) -> DynConstants:
    """Memo of derived constants per platform (and gravity override)."""
    per = _DYN_CONSTANTS.get(platform)
    if per is None:
        per = _DYN_CONSTANTS[platform] = {}
    key = platform.gravity_m_s2 if g is None else float(g)
    dc = per.get(key)
    if dc is None:
        dc = per[key] = DynConstants(platform, key)
    return dc


# ----------------------------------------------------------------------------- helpers

def flat6(x: Optional[ArrayLike], name: str, n: Optional[int]) -> Tuple[Array, Tuple[int, ...]]:
    """(..., 6) -> (N, 6) with shape and finiteness checks."""
    if x is None:
        if n is None:
            raise InvalidInputError(f'{name}: required.')
        return np.zeros((n, 6)), ()
    a, lead = as_batch(x, name)
    if n is not None and a.shape[0] != n:
        raise InvalidInputError(f'{name}: expected {n} samples like pose, got {a.shape[0]}.')
    return a, lead


def regdir(v0: Scalar, v1: Scalar, v2: Scalar, inv_scale: float, sqrt: Callable,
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
    return np.stack(regdir(v[..., 0], v[..., 1], v[..., 2], 1.0 / scale, np.sqrt, np.tanh,
                           np.maximum), axis=-1)


def solve6_checked(A: Array, b: Array, what: str) -> Array:
    """Solve the batched ``A x = b``: A (N, 6, 6), b (N, 6).

    numpy's LAPACK only: scipy's brings a second OpenBLAS thread pool, and the two
    pools' spinning threads made 6x6 solves take milliseconds on a loaded 2-core
    machine (docs/PERFORMANCE.md).
    """
    # numpy's stubs type solve() of float64 arrays as floating[Any]: cast back to float64.
    try:
        return cast(Array, np.linalg.solve(A, b[..., None])[..., 0])
    except np.linalg.LinAlgError:
        raise SingularConfigurationError(
            f'{what}: the 6x6 system is singular at this configuration.') from None


def solve6_columns(A: Array, B: Array, what: str) -> Array:
    """Batched ``A X = B`` with several right-hand sides, A (N, 6, 6), B (N, 6, k)."""
    try:
        return cast(Array, np.linalg.solve(A, B))   # floating[Any] in the stubs, see above
    except np.linalg.LinAlgError:
        raise SingularConfigurationError(
            f'{what}: the 6x6 system is singular at this configuration.') from None


def axisym_apply(n: Array, transverse: Any, axial: Any, x: Array) -> Array:
    """``I x`` for an axisymmetric inertia about axis ``n``: ``I_t x + (I_a - I_t)(n.x) n``.

    ``transverse``, ``axial``: floats, or per-leg (6, 1) arrays against ``(..., 6, 3)``.
    """
    return transverse * x + (axial - transverse) * dot3(n, x)[..., None] * n


def stack_legs(level: Groups) -> Array:
    """Stack a level's group of K arrays (N, 6 legs) into one array (N, 6 legs, K)."""
    return np.stack(level[0], axis=-1)


def dirs_leg(vg: Sequence[Scalar], w0: Scalar, w1: Scalar, w2: Scalar, inv_reg: float,
             sqrt: Callable, tanh: Callable, maximum: Callable, regdir: Callable
              ) -> Tuple[Scalar, ...]:
    """Regularised directions of ``w_leg`` (spherical joint) and ``w_leg - w_p`` (U-joint).

    ``regdir`` is :func:`regdir` (compiled code passes its compiled copy).
    """
    wl0, wl1, wl2 = vg[11], vg[12], vg[13]
    return (regdir(wl0, wl1, wl2, inv_reg, sqrt, tanh, maximum)
            + regdir(wl0 - w0, wl1 - w1, wl2 - w2, inv_reg, sqrt, tanh, maximum))


def dirs_kernel(vel: Groups, w0: Scalar, w1: Scalar, w2: Scalar, inv_reg: float,
                ops: Ops) -> Groups:
    """:func:`dirs_leg` of every group."""
    return [dirs_leg(vg, w0, w1, w2, inv_reg, ops.sqrt, ops.tanh, ops.maximum, regdir)
            for vg in vel]


# --------------------------------------------------------------------- platform wrench

def platform_world_inertia(R: Sequence[Scalar], dc: DynConstants) -> Tuple[Scalar, ...]:
    """Return the CoM offset ``c = R c^p`` and inertia ``I_c = R I_c^p R^T`` in the world.

    Returns ``c`` (3) and the upper triangle of ``I_c`` by rows (6: ``00 01 02 11 12 22``).
    """
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = R
    cp0, cp1, cp2 = dc.com
    I00, I01, I02, I10, I11, I12, I20, I21, I22 = dc.inertia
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
    return c0, c1, c2, C00, C01, C02, C11, C12, C22


def platform_kernel(R: Sequence[Scalar], w0: Scalar, w1: Scalar, w2: Scalar,
                    dc: DynConstants, world_inertia: Callable,
                    accel: Optional[Sequence[Scalar]] = None) -> Any:
    """Top assembly: ``W = M_p accel + h_p``, the wrench ``(f, m_p)`` the legs apply.

    With ``c = R c^p``, ``I_c = R I_c^p R^T``, ``[c]x`` the cross-product matrix:

    ``M_p = [[m E, -m [c]x], [m [c]x, J]]``, ``J = I_c + m (|c|^2 E - c c^T)``
    (the inertia about ``p``), ``h_p = [f_0; w x I_c w + c x f_0]``,
    ``f_0 = m w x (w x c) + m g e_z``. This is eqs 28, 30 generalised to a CoM
    offset: ``f = m (a_c + g e_z)``, ``a_c = a + wd x c + w x (w x c)``,
    ``m_p = I_c wd + w x I_c w + c x f``.

    ``world_inertia`` is :func:`platform_world_inertia` (compiled code passes its compiled
    copy). Returns ``(M_p, h_p)`` as nested tuples (rows), or ``W`` (6 components) when
    ``accel`` is given (the product uses the block structure above).
    """
    c0, c1, c2, C00, C01, C02, C11, C12, C22 = world_inertia(R, dc)
    m = dc.mass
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


def platform_matrix(M: Sequence[Sequence[Scalar]], h: Sequence[Scalar]) -> Tuple[Array, Array]:
    """Nested ``(M_p, h_p)`` of :func:`platform_kernel` (on (N, 1) columns) -> (N, 6, 6), (N, 6).

    An entry is an (N, 1) column or a constant (the mass) that broadcasts over the batch.
    """
    n = np.shape(h[3])[0]
    Mo = np.zeros((n, 6, 6))
    for i, row in enumerate(M):
        for j, e in enumerate(row):
            if e is not _Z:
                Mo[:, i, j] = np.reshape(e, -1)
    return Mo, np.concatenate(h, axis=-1)


def wrench_array(W: Sequence[Array]) -> Array:
    """Six (N, 1) columns -> (N, 6)."""
    return np.concatenate(W, axis=-1)


def platform_wrench(platform: Platform, pose: ArrayLike, twist: ArrayLike,
                    accel: ArrayLike) -> Array:
    r"""Wrench the legs must apply to the top assembly for the given motion.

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
        f = m (a_c + g e_z), \quad
        a_c = a_p + \dot\omega \times c + \omega \times (\omega \times c),\\
        m_p = I_c \dot\omega + \omega \times I_c \omega + c \times f,
        \quad I_c = R I_c^p R^T.

    With ``c = 0`` this is the paper's ``m^p (a_p + g k)`` and
    ``I alpha + P`` (eq 31, with the full tensor instead of its diagonal).
    """
    P, lead = as_poses(pose)
    V = as_twists(twist, P)
    A = as_accels(accel, P)
    dc = dyn_constants(platform)
    R = rotation_parts(P)
    v = sample_parts(V)
    W = platform_kernel(R, v[3], v[4], v[5], dc, platform_world_inertia, sample_parts(A))
    return unbatch(wrench_array(W), lead)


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


