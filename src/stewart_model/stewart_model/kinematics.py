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

Every public function accepts shape (6,) or (..., 6) and its outputs keep the leading
shape; inside, everything is a batch (N, 6) (:func:`as_batch` lifts the input, :func:`unbatch`
gives the caller's shape back: the one place where one sample and a batch differ).
Velocity outputs are exactly linear in ``twist``; acceleration outputs are
affine in ``accel`` with velocity-product terms.

Implementation (docs/PERFORMANCE.md)
------------------------------------
The leg equations are written once, each in a per-leg *kernel*
(:func:`length_leg`, :func:`ujoint_leg`, :func:`velocity_leg`, :func:`accel_leg`,
:func:`angular_leg`); :func:`pose_kernel`, :func:`velocity_kernel`, ... map one
over a list of leg groups. A kernel takes and returns vector components as
"scalars" and runs unchanged on

* floats, compiled by numba (:mod:`stewart_model.kernels`), leg by leg: the 1 kHz paths
  (feedforward, forward kinematics, the plant step) and the compiled batch loops;
* numpy arrays: samples x legs ``(N, 6)``, or stacks of twists ``(N, 7, 6)`` (the exact
  model's partial velocities), a single sample being a batch of one. Batches are
  processed in blocks of :data:`CHUNK_SAMPLES` samples so temporaries stay in
  the CPU cache.

The dynamics modules call the same kernels. :class:`LegKinematics` computes
each level (pose, velocity, acceleration, leg angular acceleration) on first
access to one of its fields, so a caller that needs only lengths pays only for
the pose level.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidInputError, StrokeLimitError
from .geometry import Platform
from .rotations import (angular_accel_to_euler_accels, angular_velocity_to_euler_rates,
                        euler_accels_to_angular_accel, euler_derivatives_to_angular,
                        euler_rates_to_angular_velocity, rotation_matrix)

__all__ = [
    'CHUNK_SAMPLES',
    'DOF_NAMES',
    'LEVELS',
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
    'pose_derivatives_to_twist_accel',
    'accel_to_pose_accels',
]

#: The six pose components in the order of every pose, twist and acceleration vector here:
#: position of ``p`` [m], then roll, pitch, yaw [rad] (one home: the controller's mask and the
#: simulator's profiles name DOFs by these).
DOF_NAMES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')

Array = NDArray[np.float64]
Scalar = Any            # a Python float or a numpy array (duck-typed kernels)

#: Samples per block in the batch paths. Blocks of ~2k samples keep each
#: temporary (~100 kB) in the CPU cache: about 4x faster than whole-batch
#: arrays at 1e5 samples; results do not depend on it beyond rounding.
CHUNK_SAMPLES = 2048


# ----------------------------------------------------------------- input checks

def _finite_or_raise(a: Array, name: str) -> None:
    """Raise naming the first non-finite entry of ``a`` ((w,) or (N, w))."""
    flat = a.reshape(-1, a.shape[-1])
    finite = np.isfinite(flat)
    if not finite.all():
        k, j = np.argwhere(~finite)[0]
        raise InvalidInputError(f'{name}: non-finite value {float(flat[k, j])!r} at sample '
                                f'{int(k)}, component {int(j)}; all values must be finite.')


def as_batch(x: ArrayLike, name: str, like: Optional[Array] = None,
             width: int = 6) -> Tuple[Array, Tuple[int, ...]]:
    """Own copy of ``x`` as a batch (N, width), plus the caller's lead shape.

    The one place where one sample and a batch differ: a sample (width,) becomes a batch
    of one with lead shape ``()``, (..., width) is flattened to (N, width); :func:`unbatch`
    gives results the lead shape back. With ``like`` (the checked poses) the sample count
    must match. The copy makes lazily computed results immune to later changes of the
    caller's array.

    Raises
    ------
    InvalidInputError
        Not of shape (..., width), a non-finite value (naming sample and component), or a
        sample count other than ``like``'s.
    """
    a = np.array(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != width:
        raise InvalidInputError(f'{name}: expected shape (..., {width}), got {a.shape}.')
    lead = a.shape[:-1]
    a = a.reshape(-1, width)
    # One sum detects NaN/inf (an overflow of the sum only costs the exact check, silently:
    # finite values whose sum overflows are valid input).
    with np.errstate(over='ignore', invalid='ignore'):
        total = np.add.reduce(a, axis=None)
    if not math.isfinite(total):
        _finite_or_raise(a, name)
    if like is not None and a.shape[0] != like.shape[0]:
        raise InvalidInputError(f'{name}: expected {like.shape[0]} samples like pose, '
                                f'got {a.shape[0]}.')
    return a, lead


def unbatch(a: Array, lead: Tuple[int, ...]) -> Array:
    """Return a batch result (N, ...) in the caller's lead shape ``lead + a.shape[1:]``.

    ``lead`` is what :func:`as_batch` returned (``()`` for one sample: the sample's own
    shape comes back).
    """
    return a.reshape(lead + a.shape[1:])


#: Largest position component of a pose the model accepts [m]. Any bound far above a Stewart
#: platform's workspace and far below ~1.3e154 m (where the squares of the leg vectors
#: overflow to inf, and the kinematics would divide by zero or return NaN) would do.
MAX_POSITION_M = 1e6


def check_pose_range(P: Array, name: str = 'pose') -> None:
    """Raise naming the first pose of ``P`` with a position beyond :data:`MAX_POSITION_M`.

    ``P`` is a batch of poses (N, 6) [m, rad], or one pose (6,): the compiled feedforward's
    single sample, checked on floats without array temporaries (numpy's reductions on a
    6-vector would cost a good part of that few-microsecond call).
    """
    if P.ndim == 1 and max(abs(P[0]), abs(P[1]), abs(P[2])) <= MAX_POSITION_M:
        return
    beyond = _first_beyond(P, 3, MAX_POSITION_M)
    if beyond is not None:
        k, j, v = beyond
        raise InvalidInputError(f'{name}: position component {j} of sample {k} is {v:.6g} m, '
                                f'beyond the {MAX_POSITION_M:g} m the model accepts.')


def _first_beyond(X: Array, columns: int, limit: float) -> Optional[Tuple[int, int, float]]:
    """Return (sample, component, value) of the first of ``X[..., :columns]`` beyond ``limit``."""
    flat = X.reshape(-1, X.shape[-1])
    bad = np.abs(flat[:, :columns]) > limit
    if not bad.any():
        return None
    k, j = (int(v) for v in np.argwhere(bad)[0])
    return k, j, float(flat[k, j])


#: Largest twist component the model accepts [m/s, rad/s]. Far above any Stewart platform's
#: motion and far below where the products the model forms (``w x (w x r)``, ``|v_T|^2 / l``,
#: the regularised friction directions) overflow: twists of ~1e154 gave NaN forces, silently.
MAX_TWIST_COMPONENT = 1e6
#: Largest acceleration component the model accepts [m/s^2, rad/s^2] (the same reasoning).
MAX_ACCEL_COMPONENT = 1e9


def check_motion_range(X: Array, name: str, limit: float, units: Tuple[str, str]) -> None:
    """Raise naming the first sample of ``X`` with a component beyond ``limit``.

    ``X`` is a batch of twists or accelerations (N, 6), or one (6,); ``units`` name the
    linear and the angular components (e.g. ``('m/s', 'rad/s')``). One sample (6,) is
    checked on floats, as in :func:`check_pose_range`.
    """
    if X.ndim == 1 and max(map(abs, X.tolist())) <= limit:
        return
    beyond = _first_beyond(X, X.shape[-1], limit)
    if beyond is not None:
        k, j, v = beyond
        unit = units[0] if j < 3 else units[1]
        raise InvalidInputError(f'{name}: component {j} of sample {k} is {v:.6g} {unit}, '
                                f'beyond the {limit:g} {unit} the model accepts.')


def check_twist_range(V: Array, name: str = 'twist') -> None:
    """:func:`check_motion_range` of twists [m/s, rad/s] (:data:`MAX_TWIST_COMPONENT`)."""
    check_motion_range(V, name, MAX_TWIST_COMPONENT, ('m/s', 'rad/s'))


def check_accel_range(A: Array, name: str = 'accel') -> None:
    """:func:`check_motion_range` of accelerations [m/s^2, rad/s^2] (``MAX_ACCEL_COMPONENT``)."""
    check_motion_range(A, name, MAX_ACCEL_COMPONENT, ('m/s^2', 'rad/s^2'))


def as_twists(x: ArrayLike, like: Array) -> Array:
    """:func:`as_batch` of twists like the poses ``like``, in :func:`check_twist_range`."""
    V = as_batch(x, 'twist', like)[0]
    check_twist_range(V)
    return V


def as_accels(x: ArrayLike, like: Array) -> Array:
    """:func:`as_batch` of accelerations like ``like``, in range (:func:`check_accel_range`)."""
    A = as_batch(x, 'accel', like)[0]
    check_accel_range(A)
    return A


def as_poses(x: ArrayLike, name: str = 'pose') -> Tuple[Array, Tuple[int, ...]]:
    """:func:`as_batch` of poses: also refuses positions beyond :data:`MAX_POSITION_M`."""
    P, lead = as_batch(x, name)
    check_pose_range(P, name)
    return P, lead


# ---------------------------------------------------------------- array helpers

def cross3(a: Array, b: Array) -> Array:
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


def dot3(a: Array, b: Array) -> Array:
    return (a * b).sum(axis=-1)


class Ops:
    """The few non-arithmetic functions a kernel needs.

    numpy's here (:data:`ARRAY_OPS`); compiled code passes its own to the ``*_leg`` functions.
    """

    __slots__ = ('sqrt', 'tanh', 'maximum')

    def __init__(self, sqrt: Callable, tanh: Callable, maximum: Callable) -> None:
        self.sqrt, self.tanh, self.maximum = sqrt, tanh, maximum


ARRAY_OPS = Ops(np.sqrt, np.tanh, np.maximum)


def rotation_entries(roll: float, pitch: float, yaw: float) -> Tuple[float, ...]:
    """Return the nine entries of :func:`~stewart_model.rotations.rotation_matrix`, row by row.

    The same formula for one sample as floats (no array overhead); a test
    holds it equal to ``rotation_matrix``.
    """
    ca, sa, cb, sb = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cg, sg = math.cos(yaw), math.sin(yaw)
    return (cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa,
            sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa,
            -sb, cb * sa, cb * ca)


# -------------------------------------------------------- per-platform constants

class KinConstants:
    """Platform geometry laid out for the kernels (built once per platform).

    ``legs[i]`` = ``(T_i^p, B_i, u1_i^p)`` as nine floats (per-leg loop);
    ``leg_arrays`` = the same nine quantities as (6,) arrays (vectorised kernels);
    ``leg_table`` = the (6, 9) array (compiled code).
    """

    __slots__ = ('legs', 'leg_arrays', 'leg_table', 'neutral_height_m', '__weakref__')

    def __init__(self, platform: Platform) -> None:
        table = np.concatenate([platform.top_joints_platform, platform.base_joints_world,
                                platform.ujoint_axes_platform], axis=1)          # (6, 9)
        self.legs: List[Tuple[float, ...]] = [tuple(row) for row in table.tolist()]
        self.leg_table = np.ascontiguousarray(table)          # (6, 9), for compiled code
        self.leg_table.flags.writeable = False
        cols = np.ascontiguousarray(table.T)
        cols.flags.writeable = False
        self.leg_arrays: Tuple[Array, ...] = tuple(cols)
        self.neutral_height_m = float(platform.neutral_height_m)


# Derived, immutable data keyed weakly by the (immutable) platform: a memo, not state.
_KIN_CONSTANTS: 'weakref.WeakKeyDictionary[Platform, KinConstants]' = (
    weakref.WeakKeyDictionary())


def kin_constants(platform: Platform) -> KinConstants:
    try:
        return _KIN_CONSTANTS[platform]
    except KeyError:
        const = _KIN_CONSTANTS[platform] = KinConstants(platform)
        return const


# ------------------------------------------------------------------- kernels
#
# A kernel maps a list of *leg groups* to a list of output tuples. The numpy paths pass
# one group whose entries are arrays with samples first and the leg as the last axis
# ((N, 6), (N, 7, 6)); per-sample inputs are (N, 1) columns that broadcast against them.
# Compiled code calls the ``*_leg`` functions on one leg's floats. Tuple layouts:
#   pose:     r(0-2) = R T^p, d(3-5) = T - B, l(6), 1/l(7), n(8-10), u1(11-13),
#             y_leg(14-16), m(17-19) = u1 x y_leg, 1/|n x u1|(20)
#   velocity: w x r(0-2), v_T(3-5), l'(6), n'(7-9), omega_s(10), omega_leg(11-13)
#   accel:    a_T(0-2), l''(3), n''(4-6)
#   angular:  omega_s'(0), omega_leg'(1-3)

PR, PD, PL, PIL, PN, PU, PY, PM, PIS = 0, 3, 6, 7, 8, 11, 14, 17, 20
VWR, VT, VLD, VND, VSP, VWL = 0, 3, 6, 7, 10, 11
AT, ALDD, ANDD = 0, 3, 4
GSPD, GAL = 0, 1

Groups = List[Tuple[Scalar, ...]]


def pose_kernel(R: Sequence[Scalar], px: Scalar, py: Scalar, pz: Scalar,
                legs: Sequence[Sequence[Scalar]], sqrt: Callable,
                ujoint: bool = True) -> Groups:
    """Eqs 17-20, 24 and the U-joint axes; ``legs`` holds ``(T^p, B, u1^p)`` per group.

    :func:`length_kernel` then :func:`ujoint_kernel`; ``ujoint=False`` stops
    after the first (lengths, Jacobian).
    """
    lengths = length_kernel(R, px, py, pz, legs, sqrt)
    return ujoint_kernel(R, lengths, legs, sqrt) if ujoint else lengths


# Each leg equation is one ``*_leg`` function of one group (one leg's floats, or arrays over
# legs and samples); the ``*_kernel`` functions map it over a list of groups. Compiled code
# (:mod:`.kernels`) calls the ``*_leg`` functions directly, leg by leg, on floats held in
# registers: no list is built there.

def length_leg(R: Sequence[Scalar], px: Scalar, py: Scalar, pz: Scalar,
               leg: Sequence[Scalar], sqrt: Callable) -> Tuple[Scalar, ...]:
    """Eqs 17-20 for one group: ``r = R T^p``, ``d = p + r - B``, ``l = |d|``, ``n = d/l``."""
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = R
    t0, t1, t2, b0, b1, b2 = leg[0], leg[1], leg[2], leg[3], leg[4], leg[5]
    r0 = R00 * t0 + R01 * t1 + R02 * t2
    r1 = R10 * t0 + R11 * t1 + R12 * t2
    r2 = R20 * t0 + R21 * t1 + R22 * t2
    d0 = r0 + px - b0
    d1 = r1 + py - b1
    d2 = r2 + pz - b2
    length = sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    il = 1.0 / length
    return (r0, r1, r2, d0, d1, d2, length, il, d0 * il, d1 * il, d2 * il)


def length_kernel(R: Sequence[Scalar], px: Scalar, py: Scalar, pz: Scalar,
                  legs: Sequence[Sequence[Scalar]], sqrt: Callable) -> Groups:
    """:func:`length_leg` of every group."""
    return [length_leg(R, px, py, pz, leg, sqrt) for leg in legs]


def ujoint_leg(R: Sequence[Scalar], lg: Tuple[Scalar, ...], leg: Sequence[Scalar],
               sqrt: Callable) -> Tuple[Scalar, ...]:
    """Eq 24 and the U-joint axes, appended to one :func:`length_leg` group.

    ``u1 = R u1^p``, ``s = n x u1``, ``y = s/|s|``, ``m = u1 x y`` (unit: ``u1``,
    ``y`` orthonormal) and ``n . m = |s|``.
    """
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = R
    u0, u1, u2 = leg[6], leg[7], leg[8]
    n0, n1, n2 = lg[8], lg[9], lg[10]
    q0 = R00 * u0 + R01 * u1 + R02 * u2
    q1 = R10 * u0 + R11 * u1 + R12 * u2
    q2 = R20 * u0 + R21 * u1 + R22 * u2
    s0 = n1 * q2 - n2 * q1
    s1 = n2 * q0 - n0 * q2
    s2 = n0 * q1 - n1 * q0
    isg = 1.0 / sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    y0 = s0 * isg
    y1 = s1 * isg
    y2 = s2 * isg
    return lg + (q0, q1, q2, y0, y1, y2,
                 q1 * y2 - q2 * y1, q2 * y0 - q0 * y2, q0 * y1 - q1 * y0, isg)


def ujoint_kernel(R: Sequence[Scalar], lengths: Groups, legs: Sequence[Sequence[Scalar]],
                  sqrt: Callable) -> Groups:
    """:func:`ujoint_leg` of every group."""
    return [ujoint_leg(R, lg, leg, sqrt) for lg, leg in zip(lengths, legs)]


def velocity_leg(pg: Sequence[Scalar], v0: Scalar, v1: Scalar, v2: Scalar,
                 w0: Scalar, w1: Scalar, w2: Scalar) -> Tuple[Scalar, ...]:
    """Eq 22 and the U-joint spin for the twist ``(v, w)``, one group.

    ``v_T = v + w x r``, ``l' = n . v_T``, ``n' = (v_T - l' n)/l``. The leg may
    rotate relative to the platform only about ``u1`` and ``y``, so
    ``(omega_leg - w) . m = 0`` with ``omega_leg = n x n' + omega_s n`` and
    ``n . m = |s|``: ``omega_s = (w - n x n') . m / |s|``.
    """
    r0, r1, r2, il, n0, n1, n2 = pg[0], pg[1], pg[2], pg[7], pg[8], pg[9], pg[10]
    m0, m1, m2, isg = pg[17], pg[18], pg[19], pg[20]
    wr0 = w1 * r2 - w2 * r1
    wr1 = w2 * r0 - w0 * r2
    wr2 = w0 * r1 - w1 * r0
    vt0 = v0 + wr0
    vt1 = v1 + wr1
    vt2 = v2 + wr2
    ld = n0 * vt0 + n1 * vt1 + n2 * vt2
    nd0 = (vt0 - ld * n0) * il
    nd1 = (vt1 - ld * n1) * il
    nd2 = (vt2 - ld * n2) * il
    p0 = n1 * nd2 - n2 * nd1
    p1 = n2 * nd0 - n0 * nd2
    p2 = n0 * nd1 - n1 * nd0
    sp = ((w0 - p0) * m0 + (w1 - p1) * m1 + (w2 - p2) * m2) * isg
    return (wr0, wr1, wr2, vt0, vt1, vt2, ld, nd0, nd1, nd2, sp,
            p0 + sp * n0, p1 + sp * n1, p2 + sp * n2)


def velocity_kernel(pose: Groups, v0: Scalar, v1: Scalar, v2: Scalar,
                    w0: Scalar, w1: Scalar, w2: Scalar) -> Groups:
    """:func:`velocity_leg` of every group."""
    return [velocity_leg(pg, v0, v1, v2, w0, w1, w2) for pg in pose]


def accel_leg(pg: Sequence[Scalar], vg: Sequence[Scalar], w0: Scalar, w1: Scalar,
              w2: Scalar, a0: Scalar, a1: Scalar, a2: Scalar,
              wd0: Scalar, wd1: Scalar, wd2: Scalar) -> Tuple[Scalar, ...]:
    """Leg length and direction accelerations for the platform acceleration ``(a, wd)``.

    Corrected eq 23 ``a_T = a + wd x r + w x (w x r)``;
    ``l'' = n . a_T + (|v_T|^2 - l'^2)/l``, ``n'' = (a_T - l'' n - 2 l' n')/l``.
    """
    r0, r1, r2, il, n0, n1, n2 = pg[0], pg[1], pg[2], pg[7], pg[8], pg[9], pg[10]
    wr0, wr1, wr2, vt0, vt1, vt2 = vg[0], vg[1], vg[2], vg[3], vg[4], vg[5]
    ld, nd0, nd1, nd2 = vg[6], vg[7], vg[8], vg[9]
    at0 = a0 + (wd1 * r2 - wd2 * r1) + (w1 * wr2 - w2 * wr1)
    at1 = a1 + (wd2 * r0 - wd0 * r2) + (w2 * wr0 - w0 * wr2)
    at2 = a2 + (wd0 * r1 - wd1 * r0) + (w0 * wr1 - w1 * wr0)
    ldd = (n0 * at0 + n1 * at1 + n2 * at2
           + (vt0 * vt0 + vt1 * vt1 + vt2 * vt2 - ld * ld) * il)
    c = 2.0 * ld
    return (at0, at1, at2, ldd, (at0 - ldd * n0 - c * nd0) * il,
            (at1 - ldd * n1 - c * nd1) * il, (at2 - ldd * n2 - c * nd2) * il)


def accel_kernel(pose: Groups, vel: Groups, w0: Scalar, w1: Scalar, w2: Scalar,
                 a0: Scalar, a1: Scalar, a2: Scalar,
                 wd0: Scalar, wd1: Scalar, wd2: Scalar) -> Groups:
    """:func:`accel_leg` of every group."""
    return [accel_leg(pg, vg, w0, w1, w2, a0, a1, a2, wd0, wd1, wd2)
            for pg, vg in zip(pose, vel)]


def angular_leg(pg: Sequence[Scalar], vg: Sequence[Scalar], ag: Sequence[Scalar],
                w0: Scalar, w1: Scalar, w2: Scalar, wd0: Scalar, wd1: Scalar,
                wd2: Scalar) -> Tuple[Scalar, ...]:
    """Leg angular acceleration ``n x n'' + omega_s' n + omega_s n'`` and ``omega_s'``.

    Differentiating ``(omega_leg - w) . m = 0``:
    ``omega_s' |s| = (wd - n x n'' - omega_s n') . m - (omega_leg - w) . m'``.
    ``(u1, y, m)`` is orthonormal with ``u1' = w x u1`` and ``y' = omega_leg x y``,
    and ``omega_rel = omega_leg - w`` has no ``m`` component, so
    ``omega_rel . m' = (omega_rel . u1)(w . y) - (omega_rel . y)(omega_leg . u1)``
    (a test checks it against the direct ``m' = u1' x y + u1 x y'``).
    """
    n0, n1, n2, q0, q1, q2 = pg[8], pg[9], pg[10], pg[11], pg[12], pg[13]
    y0, y1, y2, m0, m1, m2, isg = pg[14], pg[15], pg[16], pg[17], pg[18], pg[19], pg[20]
    nd0, nd1, nd2, sp, wl0, wl1, wl2 = vg[7], vg[8], vg[9], vg[10], vg[11], vg[12], vg[13]
    ndd0, ndd1, ndd2 = ag[4], ag[5], ag[6]
    ai0 = n1 * ndd2 - n2 * ndd1 + sp * nd0
    ai1 = n2 * ndd0 - n0 * ndd2 + sp * nd1
    ai2 = n0 * ndd1 - n1 * ndd0 + sp * nd2
    leg_u = wl0 * q0 + wl1 * q1 + wl2 * q2
    leg_y = wl0 * y0 + wl1 * y1 + wl2 * y2
    plat_y = w0 * y0 + w1 * y1 + w2 * y2
    rel = (leg_u - (w0 * q0 + w1 * q1 + w2 * q2)) * plat_y - (leg_y - plat_y) * leg_u
    spd = ((wd0 - ai0) * m0 + (wd1 - ai1) * m1 + (wd2 - ai2) * m2 - rel) * isg
    return (spd, ai0 + spd * n0, ai1 + spd * n1, ai2 + spd * n2)


def angular_kernel(pose: Groups, vel: Groups, acc: Groups, w0: Scalar, w1: Scalar,
                   w2: Scalar, wd0: Scalar, wd1: Scalar, wd2: Scalar) -> Groups:
    """:func:`angular_leg` of every group."""
    return [angular_leg(pg, vg, ag, w0, w1, w2, wd0, wd1, wd2)
            for pg, vg, ag in zip(pose, vel, acc)]


def frame_kernel(pose: Groups) -> Groups:
    """``x_leg = y_leg x n``, the first column of the leg frame."""
    out = []
    for pg in pose:
        n0, n1, n2 = pg[8:11]
        y0, y1, y2 = pg[14:17]
        out.append((y1 * n2 - y2 * n1, y2 * n0 - y0 * n2, y0 * n1 - y1 * n0))
    return out


# ------------------------------------------------------------ level drivers

def sample_parts(X: Array) -> Tuple[Array, ...]:
    """Split a batch of 6-vectors (N, 6) into six (N, 1) columns."""
    return tuple(X[:, k:k + 1] for k in range(6))


def rotation_parts(P: Array) -> Tuple[Array, ...]:
    """Rotation entries of a batch of poses (N, 6), as nine (N, 1) columns (row by row)."""
    R = rotation_matrix(P[:, 3:]).reshape(-1, 9)
    return tuple(R[:, k:k + 1] for k in range(9))


def pose_array(kc: KinConstants, P: Array, ujoint: bool = True
                ) -> Tuple[Tuple[Array, ...], Groups]:
    """Poses (N, 6), vectorised over legs: rotation entries and the pose group."""
    R = rotation_parts(P)
    x, y, z = sample_parts(P)[:3]
    return R, pose_kernel(R, x, y, z + kc.neutral_height_m, (kc.leg_arrays,), np.sqrt,
                          ujoint)


def _blocked(n: int, fn: Callable[[int, int], Sequence[Array]]) -> Tuple[Array, ...]:
    """Run ``fn(i, j)`` (arrays with samples first) over sample blocks and join them."""
    if n <= CHUNK_SAMPLES:
        return tuple(fn(0, n))
    out: List[Array] = []
    for i in range(0, n, CHUNK_SAMPLES):
        j = min(i + CHUNK_SAMPLES, n)
        part = fn(i, j)
        if i == 0:
            out = [np.empty((n,) + np.shape(a)[1:]) for a in part]
        for o, a in zip(out, part):
            o[i:j] = a
    return tuple(out)


def _rows(group: Sequence[Array], i: int, j: int) -> Groups:
    """Return samples ``i:j`` of an array-mode level (a one-group list)."""
    return [tuple(a[i:j] for a in group)]


# ------------------------------------------------------------------- results

def _legs_scalar(level: Groups, k: int) -> Array:
    """Per-leg scalar ``k`` of a level (one group): (N, 6)."""
    return level[0][k]


def _legs_vector(level: Groups, k: int) -> Array:
    """Per-leg vector at ``k..k+2`` of a level (one group): (N, 6, 3)."""
    g = level[0]
    return np.stack((g[k], g[k + 1], g[k + 2]), axis=-1)


#: Names of the levels a :class:`LegKinematics` computes on demand.
LEVELS = ('rotation', 'pose', 'velocity', 'accel', 'angular', 'frame')


class _Field:
    """A public :class:`LegKinematics` array, computed on first access and then kept.

    A typed descriptor, so IDEs and type checkers see each field as an ndarray attribute;
    the getter of each lives in ``_FIELD_GETTERS`` (below the class: it uses the kernels).
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, obj: None, owner: Optional[type] = None) -> '_Field': ...

    @overload
    def __get__(self, obj: 'LegKinematics', owner: Optional[type] = None) -> Array: ...

    def __get__(self, obj: Optional['LegKinematics'], owner: Optional[type] = None) -> Any:
        if obj is None:
            return self
        value = obj._cache.get(self.name)
        return obj._field(self.name) if value is None else value


class LegKinematics:
    """Leg kinematics for a batch of poses; leading shape ``S`` as the input pose.

    Returned by :func:`inverse_kinematics`. Each attribute is computed on first
    access (with the rest of its level: pose, velocity, acceleration, leg
    angular acceleration) and then kept; the arrays are read-only.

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

    __slots__ = ('platform', '_kc', '_P', '_V', '_A', '_lead', '_levels', '_cache')


    # The public fields (documented above; computed lazily, read-only arrays).
    pose = _Field()
    twist = _Field()
    accel = _Field()
    rotation = _Field()
    platform_position_world = _Field()
    top_joints_world = _Field()
    top_joints_rel_world = _Field()
    leg_vectors = _Field()
    lengths_m = _Field()
    unit_vectors = _Field()
    top_joint_velocity_world = _Field()
    top_joint_accel_world = _Field()
    length_rates_m_s = _Field()
    length_accels_m_s2 = _Field()
    unit_rates = _Field()
    unit_accels = _Field()
    ujoint_axes_world = _Field()
    leg_frames = _Field()
    leg_spin_rates_rad_s = _Field()
    leg_spin_accels_rad_s2 = _Field()
    leg_angular_velocity_world = _Field()
    leg_angular_accel_world = _Field()
    leg_angular_velocity_leg = _Field()
    leg_angular_accel_leg = _Field()

    FIELDS: Tuple[str, ...] = tuple(n for n, v in list(locals().items()) if isinstance(v, _Field))
    """Names of the public attributes."""

    def __init__(self, platform: Platform, pose: Array, twist: Array,
                 accel: Optional[Array], lead: Tuple[int, ...]) -> None:
        self.platform = platform
        self._kc = kin_constants(platform)
        self._P, self._V, self._A = pose, twist, accel     # accel None: zero (not given)
        self._lead = lead
        self._levels: Dict[str, Any] = {}
        self._cache: Dict[str, Array] = {}

    def __repr__(self) -> str:
        return (f'LegKinematics(sample shape {self._lead}, levels computed: '
                f'{", ".join(sorted(self._levels)) or "none"})')

    def level(self, name: str) -> Any:
        """Kernel outputs of one of :data:`LEVELS`, computed on first use.

        A list of one tuple of (N, 6) arrays (tuple layouts in the module source; one
        sample is a batch of one). Used by the dynamics modules; not needed for the public
        attributes.
        """
        lv = self._levels.get(name)
        if lv is None:
            lv = self._levels[name] = self._compute(name)
        return lv

    def _compute(self, name: str) -> Any:
        P, kc = self._P, self._kc                 # batches (N, 6), computed in blocks
        N = P.shape[0]
        if name in ('rotation', 'pose'):
            res = _blocked(N, lambda i, j: (lambda r: r[0] + r[1][0])(pose_array(kc, P[i:j])))
            self._levels['rotation'] = res[:9]
            return res[:9] if name == 'rotation' else [res[9:]]
        if name in ('velocity', 'accel', 'angular'):
            return [_blocked(N, self._motion_block(name))]
        if name == 'frame':
            return frame_kernel(self.level('pose'))
        raise KeyError(f'LegKinematics.level: unknown level {name!r}; valid levels are '
                       f'{", ".join(repr(x) for x in LEVELS)}.')

    def _motion_block(self, name: str) -> Callable[[int, int], Sequence[Array]]:
        """Return the kernel of motion level ``name`` on samples ``i:j`` (:func:`_blocked`)."""
        V, A = self._V, self._A
        pose = self.level('pose')[0]

        def accels(i: int, j: int) -> Tuple[Any, ...]:
            return (0.0,) * 6 if A is None else sample_parts(A[i:j])

        if name == 'velocity':
            return lambda i, j: velocity_kernel(_rows(pose, i, j), *sample_parts(V[i:j]))[0]
        vel = self.level('velocity')[0]
        if name == 'accel':
            return lambda i, j: accel_kernel(_rows(pose, i, j), _rows(vel, i, j),
                                             *sample_parts(V[i:j])[3:], *accels(i, j))[0]
        acc = self.level('accel')[0]
        return lambda i, j: angular_kernel(_rows(pose, i, j), _rows(vel, i, j),
                                           _rows(acc, i, j), *sample_parts(V[i:j])[3:],
                                           *accels(i, j)[3:])[0]

    def _field(self, name: str) -> Array:
        value = unbatch(_FIELD_GETTERS[name](self), self._lead)
        value.flags.writeable = False          # internal or fresh: never written again
        self._cache[name] = value
        return value


def _get_rotation(k: LegKinematics) -> Array:
    return np.concatenate(k.level('rotation'), axis=1).reshape(-1, 3, 3)


def _get_position(k: LegKinematics) -> Array:
    p = k._P[..., :3].copy()
    p[..., 2] += k._kc.neutral_height_m
    return p


def _get_top_joints(k: LegKinematics) -> Array:
    return _legs_vector(k.level('pose'), PR) + _get_position(k)[..., None, :]


def _frames(k: LegKinematics) -> Array:
    pose = k.level('pose')
    x = _legs_vector(k.level('frame'), 0)
    return np.stack([x, _legs_vector(pose, PY), _legs_vector(pose, PN)], axis=-1)


def _leg_frame_components(k: LegKinematics, vec: Array) -> Array:
    return np.einsum('...ji,...j->...i', _frames(k), vec)


def _input(attr: str) -> Callable[[LegKinematics], Array]:
    def get(k: LegKinematics) -> Array:
        value = getattr(k, attr)
        return np.zeros_like(k._P) if value is None else value
    return get


def _scalar(level: str, k: int) -> Callable[[LegKinematics], Array]:
    return lambda kin: _legs_scalar(kin.level(level), k)


def _vector(level: str, k: int) -> Callable[[LegKinematics], Array]:
    return lambda kin: _legs_vector(kin.level(level), k)


_FIELD_GETTERS: Dict[str, Callable[[LegKinematics], Array]] = {
    'pose': _input('_P'),
    'twist': _input('_V'),
    'accel': _input('_A'),
    'rotation': _get_rotation,
    'platform_position_world': _get_position,
    'top_joints_world': _get_top_joints,
    'top_joints_rel_world': _vector('pose', PR),
    'leg_vectors': _vector('pose', PD),
    'lengths_m': _scalar('pose', PL),
    'unit_vectors': _vector('pose', PN),
    'top_joint_velocity_world': _vector('velocity', VT),
    'top_joint_accel_world': _vector('accel', AT),
    'length_rates_m_s': _scalar('velocity', VLD),
    'length_accels_m_s2': _scalar('accel', ALDD),
    'unit_rates': _vector('velocity', VND),
    'unit_accels': _vector('accel', ANDD),
    'ujoint_axes_world': _vector('pose', PU),
    'leg_frames': _frames,
    'leg_spin_rates_rad_s': _scalar('velocity', VSP),
    'leg_spin_accels_rad_s2': _scalar('angular', GSPD),
    'leg_angular_velocity_world': _vector('velocity', VWL),
    'leg_angular_accel_world': _vector('angular', GAL),
    'leg_angular_velocity_leg': lambda k: _leg_frame_components(
        k, _legs_vector(k.level('velocity'), VWL)),
    'leg_angular_accel_leg': lambda k: _leg_frame_components(
        k, _legs_vector(k.level('angular'), GAL)),
}


# One getter per declared field, and no other.
assert tuple(_FIELD_GETTERS) == LegKinematics.FIELDS


def inverse_kinematics(platform: Platform, pose: ArrayLike, twist: Optional[ArrayLike] = None,
                       accel: Optional[ArrayLike] = None) -> LegKinematics:
    r"""Leg lengths, rates, accelerations and leg angular motion for platform motion.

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
        Its fields are computed on first access (per level), so asking only for
        ``lengths_m`` costs only the pose level.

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
        \dot l = n \cdot v_T, \quad
        \dot n = (v_T - \dot l n) / l, \quad
        \ddot l = n \cdot a_T + (|v_T|^2 - \dot l^2) / l, \quad
        \ddot n = (a_T - \ddot l n - 2 \dot l \dot n) / l.

    Leg spin from the U-joint (``s = n x u1``, ``y = s/|s|``, ``m = u1 x y``):
    the leg turns relative to the platform only about ``u1`` and ``y``, so
    ``(omega_leg - omega_p) . m = 0``, hence
    ``omega_s = (omega_p - n x n') . m / |s|``; equivalently
    ``omega_s = y' . (n x y)`` from differentiating the leg frame (the tests
    check both). ``omega_s'`` follows from differentiating the constraint
    (:func:`angular_kernel`).
    """
    P, lead = as_poses(pose)
    V = np.zeros_like(P) if twist is None else as_twists(twist, P)
    A = None if accel is None else as_accels(accel, P)
    return LegKinematics(platform, P, V, A, lead)


def _lengths_flat(kc: KinConstants, P: Array) -> Array:
    """Actuated lengths (N, 6) for poses (N, 6) (blockwise)."""
    return _blocked(P.shape[0], lambda i, j: (pose_array(kc, P[i:j], False)[1][0][PL],))[0]


def leg_lengths(platform: Platform, pose: ArrayLike) -> Array:
    """Actuated leg lengths ``l_a`` [m] only (eq 24); shape ``pose.shape[:-1] + (6,)``.

    The cheap path for callers that need no rates (e.g. a 1 kHz controller).
    """
    P, lead = as_poses(pose)
    return unbatch(_lengths_flat(kin_constants(platform), P), lead)


def jacobian_rows(pose: Sequence[Scalar]) -> Tuple[Scalar, ...]:
    """Row ``[n, r x n]`` of the leg Jacobian (eq 22) from a pose tuple."""
    r0, r1, r2 = pose[0], pose[1], pose[2]
    n0, n1, n2 = pose[8], pose[9], pose[10]
    return (n0, n1, n2, r1 * n2 - r2 * n1, r2 * n0 - r0 * n2, r0 * n1 - r1 * n0)


def jacobian_flat(platform: Platform, P: Array) -> Tuple[Array, Array]:
    """Leg Jacobian (N, 6, 6) and lengths (N, 6) for flat poses (N, 6)."""
    kc = kin_constants(platform)

    def block(i: int, j: int) -> Tuple[Array, ...]:
        pose = pose_array(kc, P[i:j], False)[1][0]
        return (np.stack(jacobian_rows(pose), axis=-1), pose[PL])
    J, lengths = _blocked(P.shape[0], block)
    return J, lengths


def leg_jacobian(platform: Platform, pose: ArrayLike) -> Array:
    """Leg Jacobian ``J`` with ``l_a' = J @ twist_world``; shape ``S + (6, 6)``.

    Notes
    -----
    Row ``i`` is ``[n_i, r_i x n_i]`` (from eq 22: ``l' = n . (v + omega x r)``).
    """
    P, lead = as_poses(pose)
    J, _ = jacobian_flat(platform, P)
    return unbatch(J, lead)


def jacobian_condition_number(platform: Platform, pose: ArrayLike) -> Array:
    """2-norm condition number of :func:`leg_jacobian`; shape ``S``.

    Mixed units (m and m/rad) make it depend on the length scale; it is used
    here as a relative measure of closeness to a singularity.
    """
    P, lead = as_poses(pose)
    J, _ = jacobian_flat(platform, P)
    return unbatch(np.linalg.cond(J), lead)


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
    P, lead = as_poses(pose)
    length = _lengths_flat(kin_constants(platform), P)
    lo = platform.min_length_m + margin_m
    hi = platform.max_length_m - margin_m
    below, above = length < lo, length > hi
    bad = below | above
    ok = ~bad.any(axis=-1)
    margin = np.minimum(length - platform.min_length_m, platform.max_length_m - length)
    first = None
    if not ok.all():
        k, j = np.argwhere(bad)[0]
        first = (int(k), int(j))
    return WorkspaceReport(
        lengths_m=length.reshape(lead + (6,)), lower_limit_m=lo, upper_limit_m=hi,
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


def pose_derivatives_to_twist_accel(pose: ArrayLike, pose_rates: ArrayLike,
                                    pose_accels: ArrayLike) -> Tuple[Array, Array]:
    """World twist and acceleration from pose derivatives, in one call.

    :func:`pose_rates_to_twist` and :func:`pose_accels_to_accel` with the Euler rate matrix
    built once (the same numbers bit for bit): what a demand profile needs per sample.
    """
    pose = np.asarray(pose, dtype=float)
    rates = np.asarray(pose_rates, dtype=float)
    acc = np.asarray(pose_accels, dtype=float)
    twist = np.empty(np.broadcast_shapes(pose.shape, rates.shape))
    accel = np.empty(np.broadcast_shapes(pose.shape, rates.shape, acc.shape))
    twist[..., :3] = rates[..., :3]
    accel[..., :3] = acc[..., :3]
    twist[..., 3:], accel[..., 3:] = euler_derivatives_to_angular(pose[..., 3:], rates[..., 3:],
                                                                  acc[..., 3:])
    return twist, accel


def accel_to_pose_accels(pose: ArrayLike, pose_rates: ArrayLike, accel: ArrayLike) -> Array:
    """Pose second derivatives from the world acceleration and pose rates."""
    pose = np.asarray(pose, dtype=float)
    rates = np.asarray(pose_rates, dtype=float)
    acc = np.asarray(accel, dtype=float)
    out = np.empty(np.broadcast_shapes(pose.shape, rates.shape, acc.shape))
    out[..., :3] = acc[..., :3]
    out[..., 3:] = angular_accel_to_euler_accels(pose[..., 3:], rates[..., 3:], acc[..., 3:])
    return out
