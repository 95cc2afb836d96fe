"""Mechanical energy of the mechanism, from body velocities (independent of the Kane terms;
the power-balance tests use it)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import Platform
from ..kinematics import cross3, dot3, inverse_kinematics
from .common import axisym_apply, flat6

__all__ = ['mechanical_energy']

Array = NDArray[np.float64]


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
    P, lead = flat6(pose, 'pose', None)
    V, _ = flat6(twist, 'twist', P.shape[0])
    kin = inverse_kinematics(platform, P, V)
    g = platform.gravity_m_s2
    lo, up, pl = platform.lower_leg, platform.upper_leg, platform.per_leg
    R = kin.rotation
    c = np.einsum('nij,j->ni', R, platform.com_platform)
    w_p = V[:, 3:]
    v_c = V[:, :3] + cross3(w_p, c)
    i_c = np.einsum('nij,jk,nlk->nil', R, platform.inertia_com_platform, R)
    ke = 0.5 * platform.mass_kg * dot3(v_c, v_c) + 0.5 * dot3(
        w_p, np.einsum('nij,nj->ni', i_c, w_p))
    pe = platform.mass_kg * g * (kin.platform_position_world[:, 2] + c[:, 2])
    n = kin.unit_vectors
    w = kin.leg_angular_velocity_world
    x_l = platform.base_joints_world + lo.com_from_base_joint_m * n
    x_u = kin.top_joints_world - up.com_from_top_joint_m * n
    v_l = lo.com_from_base_joint_m * kin.unit_rates
    v_u = kin.top_joint_velocity_world - up.com_from_top_joint_m * kin.unit_rates
    # Per-leg masses and inertias, (6,) against the (N, 6) leg axis
    iw_l = axisym_apply(n, pl.lower_inertia_transverse_kg_m2[:, None],
                        pl.lower_inertia_axial_kg_m2[:, None], w)
    iw_u = axisym_apply(n, pl.upper_inertia_transverse_kg_m2[:, None],
                        pl.upper_inertia_axial_kg_m2[:, None], w)
    m_l, m_u = pl.lower_mass_kg, pl.upper_mass_kg
    ke = ke + (0.5 * m_l * dot3(v_l, v_l) + 0.5 * m_u * dot3(v_u, v_u)
               + 0.5 * dot3(w, iw_l + iw_u)).sum(axis=-1)
    pe = pe + (g * (m_l * x_l[..., 2] + m_u * x_u[..., 2])).sum(axis=-1)
    if include_actuator_inertia:
        from ..actuator import reflected_inertia_kg  # local: actuator is optional here
        ke = ke + 0.5 * reflected_inertia_kg(platform.actuator) * (
            kin.length_rates_m_s ** 2).sum(axis=-1)
    return (ke + pe).reshape(lead)
