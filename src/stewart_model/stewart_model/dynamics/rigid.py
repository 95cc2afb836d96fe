"""The ``rigid`` model: the platform alone, ``J^T F = W``.

``W`` is the top assembly's inertial + gravity wrench about ``p``
(:func:`~stewart_model.dynamics.common.platform_wrench`, eqs 28, 30 with a CoM offset);
the legs are massless and frictionless.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..kinematics import Groups, jacobian_rows
from .common import solve6_checked, stack_legs

__all__ = ['rigid_forces']

Array = NDArray[np.float64]


def rigid_forces(pose: Groups, W: Array) -> Array:
    """Axial forces ``F`` with ``J^T F = W`` for the pose groups (one sample or a block)."""
    JT = np.swapaxes(stack_legs([jacobian_rows(g) for g in pose]), -1, -2)
    return solve6_checked(JT, W, 'rigid inverse dynamics (J^T F = W)')
