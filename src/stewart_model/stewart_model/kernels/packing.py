"""A platform's data as the kernels read it: the leg table and the constants vectors.

Built in Python once per platform (the leg table is cached per platform and read-only).
"""

from __future__ import annotations

import weakref
from typing import Tuple

import numpy as np
from numpy.typing import NDArray

from .. import actuator as _act
from ..dynamics import common as _dyc
from .. import kinematics as _kin
from .. import plant_terms as _plant
from .layout import CONSTANT_NAMES, FEEDFORWARD_CONSTANT_NAMES, LEG_COLUMN_NAMES

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

_LEG_TABLES: 'weakref.WeakKeyDictionary[_plant.Platform, Array]' = weakref.WeakKeyDictionary()


def leg_table(platform: _plant.Platform) -> Array:
    """Per-leg data of the six legs as a (6, 18) array (columns :data:`LEG_COLUMN_NAMES`).

    Geometry ``(T^p, B, u1^p)`` (``kinematics._KinConstants``), then masses, inertias and
    joint friction lengths (``dynamics.common.DynConstants.leg_table``), then ``atan mu^b``: every
    per-leg parameter the compiled paths read, so an as-built platform with different legs
    runs the same compiled code. Built once per platform (the forward kinematics asks for it
    on every call) and read-only, as the compiled functions' one signature expects.
    """
    table = _LEG_TABLES.get(platform)
    if table is None:
        kc = _kin.kin_constants(platform)
        dc = _dyc.dyn_constants(platform)
        phi = np.broadcast_to(_plant.actuator_constants(platform).phi, (6,))
        table = np.ascontiguousarray(
            np.concatenate([kc.leg_table, dc.leg_table(), phi[:, None]], axis=1))
        assert table.shape == (6, len(LEG_COLUMN_NAMES))
        table.flags.writeable = False
        _LEG_TABLES[platform] = table
    return table


def pack_constants(platform: _plant.Platform, config: _plant.PlantConfig
                   ) -> Tuple[Array, Array]:
    """Platform, actuator and plant settings as ``(legs (6, 18), constants)`` float arrays."""
    kc = _kin.kin_constants(platform)
    dc = _dyc.dyn_constants(platform)
    ac = _plant.actuator_constants(platform)
    values = (kc.neutral_height_m, dc.d_l, dc.d_u, dc.g, float(dc.any_friction), dc.inv_reg,
              dc.mass) + dc.com + dc.inertia + (
              ac.k_t, ac.m_r, ac.v_reg, ac.lam, ac.r_b, float(ac.screw_friction),
              platform.min_length_m, platform.max_length_m,
              config.end_stop_stiffness_n_per_m, config.end_stop_damping_n_s_per_m,
              float(config.friction_passes), ac.limit, float(config.limit_current))
    assert len(values) == len(CONSTANT_NAMES)
    return leg_table(platform), np.array(values, dtype=float)


def pack_feedforward_constants(platform: _plant.Platform) -> Array:
    """Constants of :func:`feedforward` as one float vector (:data:`FEEDFORWARD_CONSTANT_NAMES`).

    The per-leg ones are in :func:`leg_table`.
    """
    dc = _dyc.dyn_constants(platform)
    a = platform.actuator
    values = ((platform.neutral_height_m, dc.g, dc.l_l, dc.l_u, float(dc.any_friction),
               dc.inv_reg) + dc.com + dc.inertia
              + (dc.mass, a.screw_lead_m, a.screw_radius_m, a.regularisation_velocity_m_s,
                 a.rotor_inertia_kg_m2, a.screw_inertia_kg_m2, a.torque_constant_nm_per_a,
                 _act.lead_angle_rad(a)))
    assert len(values) == len(FEEDFORWARD_CONSTANT_NAMES)
    return np.array(values, dtype=float)
