"""The package's leg functions at its public face: one sample compiled, batches through numpy.

``stewart_model.leg_lengths`` and ``stewart_model.leg_jacobian`` are these. A single pose
(6,) goes through the compiled kernel the plant, the feedforward and the forward kinematics
use (``kernels.jacobian_lengths_into``: one call, no array temporaries, about a microsecond);
a batch (..., 6) goes through the numpy kernels of :mod:`stewart_model.kinematics`, which
take batches only. Both run the same per-leg equations (``kinematics.length_leg`` and
``jacobian_rows``), so a sample's result is its row of the batch bit for bit
(``test/model/test_batching.py`` holds them to each other over random poses).

The numpy functions of :mod:`stewart_model.kinematics` keep their names: they are the
reference the compiled path is held to, and what an independent check (the controller's
numpy reference, ``stewart_control.reference``) calls.

Bad input is refused as by the numpy path, with its messages: a sample that is not six
finite values inside the model's range is handed to it, which names what is wrong.
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import kinematics
from .geometry import Platform
from .kinematics import MAX_POSITION_M

Array = NDArray[np.float64]

__all__ = ['leg_lengths', 'leg_jacobian']

def _one_pose(pose: ArrayLike) -> Optional[Array]:
    """``pose`` as a fresh (6,) float array if it is one valid sample, else None.

    A fresh C-contiguous float64 copy: the compiled kernel has one signature (a read-only or
    strided array would make numba compile another, seconds, in the caller's process).
    """
    P = np.array(pose, dtype=float)
    if P.shape != (6,):
        return None
    x, y, z, a, b, c = P.tolist()
    # A sum of finite values is finite unless it overflows (then the numpy path decides).
    if not math.isfinite(x + y + z + a + b + c) or max(abs(x), abs(y), abs(z)) > MAX_POSITION_M:
        return None
    return P


def _compiled(platform: Platform, P: Array) -> Tuple[Array, Array]:
    """Leg Jacobian (6, 6) and lengths (6,) of one checked pose, compiled."""
    from . import kernels
    J = np.empty((6, 6))
    lengths = np.empty(6)
    # kernels.leg_table is built once per platform and kept (its own cache).
    kernels.jacobian_lengths_into(P, kernels.leg_table(platform), platform.neutral_height_m, J,
                                  lengths)
    return J, lengths


def leg_lengths(platform: Platform, pose: ArrayLike) -> Array:
    """Actuated leg lengths ``l_a`` [m] (eq 24); shape ``pose.shape[:-1] + (6,)``.

    One pose (6,) [m, rad] compiled, a batch (..., 6) through
    :func:`stewart_model.kinematics.leg_lengths` (same bits, same errors).
    """
    P = _one_pose(pose)
    if P is None:
        return kinematics.leg_lengths(platform, pose)
    return _compiled(platform, P)[1]


def leg_jacobian(platform: Platform, pose: ArrayLike) -> Array:
    """Leg Jacobian ``J`` with ``l_a' = J @ twist_world``; shape ``pose.shape[:-1] + (6, 6)``.

    One pose (6,) [m, rad] compiled, a batch (..., 6) through
    :func:`stewart_model.kinematics.leg_jacobian` (same bits, same errors). Row ``i`` is
    ``[n_i, r_i x n_i]`` (eq 22).
    """
    P = _one_pose(pose)
    if P is None:
        return kinematics.leg_jacobian(platform, pose)
    return _compiled(platform, P)[0]
