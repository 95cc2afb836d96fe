"""The per-leg kernels compiled unchanged, and the glue between their tuples and arrays.

The ``*_leg`` functions of :mod:`~stewart_model.kinematics`, :mod:`~stewart_model.dynamics`,
:mod:`~stewart_model.actuator` and :mod:`~stewart_model.plant_terms` run on floats and arrays;
here they are compiled (inlined into their callers) once for every kernel module. The row
helpers read a leg's group out of the leg table and write a kernel's tuple into a row of a
2-D array (one statement per entry: a loop over a tuple indexes it at run time, far slower).
"""

from __future__ import annotations


import numpy as np
from numpy.typing import NDArray

from .. import actuator as _act
from ..dynamics import common as _dyc
from ..dynamics import enhanced as _dye
from ..dynamics import exact as _dyx
from .. import kinematics as _kin
from .. import plant_terms as _plant
from .. import rotations as _rot
from .options import _JIT, _JIT_INLINE, njit

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# ------------------------------------------------------------ compiled kernels (unchanged)

_rotation_entries = njit(_kin.rotation_entries, **_JIT_INLINE)
_length_leg = njit(_kin.length_leg, **_JIT_INLINE)
_ujoint_leg = njit(_kin.ujoint_leg, **_JIT_INLINE)
_velocity_leg = njit(_kin.velocity_leg, **_JIT_INLINE)
_accel_leg = njit(_kin.accel_leg, **_JIT_INLINE)
_angular_leg = njit(_kin.angular_leg, **_JIT_INLINE)
_jacobian_rows = njit(_kin.jacobian_rows, **_JIT_INLINE)
_rest_accels_leg = njit(_dyx.rest_accels_leg, **_JIT_INLINE)
_accel_sum_leg = njit(_dyx.accel_sum_leg, **_JIT_INLINE)
_loads_leg = njit(_dyx.loads_leg, **_JIT_INLINE)
_reactions_leg = njit(_dyx.reactions_leg, **_JIT_INLINE)
_friction_leg = njit(_dyx.friction_leg, **_JIT_INLINE)
_regdir = njit(_dyc.regdir, **_JIT_INLINE)
_dirs_leg = njit(_dyc.dirs_leg, **_JIT_INLINE)
_platform_kernel = njit(_dyc.platform_kernel, **_JIT_INLINE)
_platform_world_inertia = njit(_dyc.platform_world_inertia, **_JIT_INLINE)
_enhanced_leg = njit(_dye.enhanced_leg, **_JIT_INLINE)
_enhanced_frictionless_leg = njit(_dye.enhanced_frictionless_leg, **_JIT_INLINE)
_enhanced_friction_leg = njit(_dye.enhanced_friction_leg, **_JIT_INLINE)
_end_stop_leg = njit(_plant.end_stop_leg, **_JIT_INLINE)
_soft_limit_leg = njit(_plant.soft_limit_leg, **_JIT_INLINE)
_euler_rates_kernel = njit(_rot.euler_rates_kernel, **_JIT_INLINE)
_euler_rate_entries = njit(_rot.euler_rate_entries, **_JIT_INLINE)
_torque = njit(_act.lead_torque_kernel, **_JIT_INLINE)


# --------------------------------------------------------------------- leg table rows

@njit(**_JIT)
def _geometry_row(L: Array, i: int):
    """``(T^p, B, u1^p)`` of leg ``i`` (the kinematics' leg group)."""
    return (L[i, 0], L[i, 1], L[i, 2], L[i, 3], L[i, 4], L[i, 5], L[i, 6], L[i, 7], L[i, 8])


@njit(**_JIT)
def _constants_row(L: Array, i: int):
    """Return the leg constants of leg ``i`` (``dynamics.common.LC_*`` layout)."""
    return (L[i, 9], L[i, 10], L[i, 11], L[i, 12], L[i, 13], L[i, 14], L[i, 15], L[i, 16])


# Tuples in and out of rows of 2-D arrays (per-leg kernel results kept for a later stage),
# one statement per entry: a loop over a tuple indexes it at run time, far slower.
@njit(**_JIT)
def _put6(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]


@njit(**_JIT)
def _put7(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]


@njit(**_JIT)
def _put9(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]


@njit(**_JIT)
def _put12(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]
    A[i, 9] = t[9]
    A[i, 10] = t[10]
    A[i, 11] = t[11]


@njit(**_JIT)
def _put14(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]
    A[i, 9] = t[9]
    A[i, 10] = t[10]
    A[i, 11] = t[11]
    A[i, 12] = t[12]
    A[i, 13] = t[13]


@njit(**_JIT)
def _put21(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]
    A[i, 9] = t[9]
    A[i, 10] = t[10]
    A[i, 11] = t[11]
    A[i, 12] = t[12]
    A[i, 13] = t[13]
    A[i, 14] = t[14]
    A[i, 15] = t[15]
    A[i, 16] = t[16]
    A[i, 17] = t[17]
    A[i, 18] = t[18]
    A[i, 19] = t[19]
    A[i, 20] = t[20]


@njit(**_JIT)
def _put26(A: Array, i: int, t) -> None:
    A[i, 0] = t[0]
    A[i, 1] = t[1]
    A[i, 2] = t[2]
    A[i, 3] = t[3]
    A[i, 4] = t[4]
    A[i, 5] = t[5]
    A[i, 6] = t[6]
    A[i, 7] = t[7]
    A[i, 8] = t[8]
    A[i, 9] = t[9]
    A[i, 10] = t[10]
    A[i, 11] = t[11]
    A[i, 12] = t[12]
    A[i, 13] = t[13]
    A[i, 14] = t[14]
    A[i, 15] = t[15]
    A[i, 16] = t[16]
    A[i, 17] = t[17]
    A[i, 18] = t[18]
    A[i, 19] = t[19]
    A[i, 20] = t[20]
    A[i, 21] = t[21]
    A[i, 22] = t[22]
    A[i, 23] = t[23]
    A[i, 24] = t[24]
    A[i, 25] = t[25]


@njit(**_JIT)
def _row21(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12],
            a[13], a[14], a[15], a[16], a[17], a[18], a[19], a[20])


@njit(**_JIT)
def _row14(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12],
            a[13])


@njit(**_JIT)
def _row9(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8])


@njit(**_JIT)
def _row7(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6])


@njit(**_JIT)
def _row6(A: Array, i: int):
    a = A[i]
    return (a[0], a[1], a[2], a[3], a[4], a[5])
