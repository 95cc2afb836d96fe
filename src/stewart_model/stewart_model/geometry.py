"""Joint geometry of the platform (paper eqs 1-11) and the :class:`Platform` bundle.

Frames: world ``o`` at the base centre, z up; platform ``p`` at the top-plate
centroid, parallel to ``o`` at the neutral pose, at height ``z_p0``.

Interpretation of eqs 3-8 (recorded as a deviation in docs/MODEL.md): the paper
subtracts magnitudes in eq 3 and uses radii ``r_B``, ``r_T`` that it never
defines. We implement the intended geometry: with ``b_i`` on the base circle
(eq 6) and ``t_i`` on the top circle (eq 9, taken in the world at the neutral
pose, ``t_i0 = t_i + z_p0 e_z``), the spherical joint ``B_i`` and the universal
joint ``T_i`` lie on the straight neutral-pose segment ``b_i -> t_i0`` at
distances ``l^b`` from ``b_i`` and ``l^t`` from ``t_i0``. That reproduces
eqs 4, 5, 7 and 8 (heights ``z_p0 l^b / L_i0`` and ``-z_p0 l^t / L_i0``, angles
interpolated along the segment) exactly when the angles are read as the chord
interpolation they approximate, and eqs 10-11 hold by construction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from numpy.typing import NDArray

# The joint construction lives below params and this module (re-exported here).
from .joints import (check_geometry_consistency, default_ujoint_axes,  # noqa: F401
                     joint_angles_rad, joint_construction, joint_positions)
from .inertia import top_assembly_mass_properties
from .params import (ActuatorParams, JointFrictionParams, LowerLegParams,
                     PlatformParams,
                     UpperLegParams, as_per_leg)

__all__ = [
    'LegProperties',
    'Platform',
    'build_platform',
    'default_ujoint_axes',
    'joint_angles_rad',
    'joint_positions',
]


def _ro(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class LegProperties:
    """The per-leg parameters as read-only (6,) arrays, leg 0..5 (paper 1..6).

    Built from the per-leg fields of :class:`~stewart_model.params.PlatformParams`
    (one number repeated, or six values). Every model reads these arrays, so all
    legs alike and six equal values give the same numbers bit for bit.

    Attributes
    ----------
    lower_mass_kg, upper_mass_kg : ndarray (6,)
        ``m^l``, ``m^u`` [kg] (eqs 26, 29).
    lower_inertia_transverse_kg_m2, lower_inertia_axial_kg_m2 : ndarray (6,)
        Lower-leg inertia about its centre of mass, transverse and axial [kg m^2].
    upper_inertia_transverse_kg_m2, upper_inertia_axial_kg_m2 : ndarray (6,)
        Upper-leg inertia about its centre of mass [kg m^2].
    spherical_friction_m, universal_friction_m : ndarray (6,)
        ``c^Sl``, ``c^Ul`` [m] (eqs 26, 27, 30).
    screw_friction_coefficient : ndarray (6,)
        ``mu^b`` [-] (eq 35).
    """

    lower_mass_kg: NDArray[np.float64]
    upper_mass_kg: NDArray[np.float64]
    lower_inertia_transverse_kg_m2: NDArray[np.float64]
    lower_inertia_axial_kg_m2: NDArray[np.float64]
    upper_inertia_transverse_kg_m2: NDArray[np.float64]
    upper_inertia_axial_kg_m2: NDArray[np.float64]
    spherical_friction_m: NDArray[np.float64]
    universal_friction_m: NDArray[np.float64]
    screw_friction_coefficient: NDArray[np.float64]


def _leg_properties(params: PlatformParams) -> LegProperties:
    lo, up, jf = params.legs.lower, params.legs.upper, params.joint_friction
    return LegProperties(
        lower_mass_kg=_ro(as_per_leg(lo.mass_kg)), upper_mass_kg=_ro(as_per_leg(up.mass_kg)),
        lower_inertia_transverse_kg_m2=_ro(as_per_leg(lo.inertia_transverse_kg_m2)),
        lower_inertia_axial_kg_m2=_ro(as_per_leg(lo.inertia_axial_kg_m2)),
        upper_inertia_transverse_kg_m2=_ro(as_per_leg(up.inertia_transverse_kg_m2)),
        upper_inertia_axial_kg_m2=_ro(as_per_leg(up.inertia_axial_kg_m2)),
        spherical_friction_m=_ro(as_per_leg(jf.spherical_m)),
        universal_friction_m=_ro(as_per_leg(jf.universal_m)),
        screw_friction_coefficient=_ro(as_per_leg(params.actuator.screw_friction_coefficient)))


@dataclass(frozen=True, eq=False)
class Platform:
    """Everything the kinematic and dynamic models need, derived once from parameters.

    Attributes
    ----------
    params : PlatformParams
        The validated parameters this platform was built from.
    base_joints_world : ndarray, shape (6, 3)
        Spherical joint centres ``B_i`` in the world frame [m] (eq 7).
    top_joints_platform : ndarray, shape (6, 3)
        Universal joint centres ``T_i`` in the platform frame [m] (eq 8).
    base_stub_ends_world, top_stub_ends_platform : ndarray (6, 3) or None
        ``b_i`` (eq 6) and ``t_i`` (eq 9) [m]; None for measured joints.
    ujoint_axes_platform : ndarray, shape (6, 3)
        Unit axis of each universal joint fixed in the platform, platform frame.
    neutral_height_m : float
        ``z_p0`` [m].
    min_length_m, max_length_m : float
        Stroke limits of the actuated length ``l_a`` [m].
    neutral_lengths_m : ndarray, shape (6,)
        Actuated lengths at the neutral pose [m].
    base_angles_rad, top_angles_rad : ndarray (6,) or None
        Eq 1 angles; None for measured joints.
    mass_kg : float
        Mass of the top assembly with payload ``m^p`` [kg].
    com_platform : ndarray, shape (3,)
        Its centre of mass in the platform frame [m].
    inertia_com_platform, inertia_p_platform : ndarray, shape (3, 3)
        Its inertia about the centre of mass and about ``p``, platform axes [kg m^2].
    lower_leg, upper_leg : LowerLegParams, UpperLegParams
        Leg bodies, defaults filled (masses and inertias may be per leg: use
        ``per_leg`` for arrays).
    joint_friction : JointFrictionParams
    actuator : ActuatorParams
    gravity_m_s2 : float
        ``g`` [m/s^2], acting along ``-z``.
    per_leg : LegProperties
        Masses, inertias and friction coefficients as (6,) arrays.
    encoder_offsets_m : ndarray, shape (6,)
        Zero offsets of the leg-length encoders [m]: measured = true ``l_a`` +
        offset (``sensors.encoder_offset_m``; zeros by default). The plant adds
        them to its measurements; a controller built on a calibrated platform
        subtracts them from the measured lengths.
    """

    params: PlatformParams
    base_joints_world: NDArray[np.float64]
    top_joints_platform: NDArray[np.float64]
    base_stub_ends_world: Optional[NDArray[np.float64]]
    top_stub_ends_platform: Optional[NDArray[np.float64]]
    ujoint_axes_platform: NDArray[np.float64]
    neutral_height_m: float
    min_length_m: float
    max_length_m: float
    neutral_lengths_m: NDArray[np.float64]
    base_angles_rad: Optional[NDArray[np.float64]]
    top_angles_rad: Optional[NDArray[np.float64]]
    mass_kg: float
    com_platform: NDArray[np.float64]
    inertia_com_platform: NDArray[np.float64]
    inertia_p_platform: NDArray[np.float64]
    lower_leg: LowerLegParams
    upper_leg: UpperLegParams
    joint_friction: JointFrictionParams
    actuator: ActuatorParams
    gravity_m_s2: float
    per_leg: LegProperties
    encoder_offsets_m: NDArray[np.float64]

    @property
    def neutral_pose(self) -> NDArray[np.float64]:
        """The neutral pose, all zeros, shape (6,)."""
        return np.zeros(6)

    @property
    def stroke_m(self) -> float:
        """Usable stroke ``max_length_m - min_length_m`` [m]."""
        return self.max_length_m - self.min_length_m


def build_platform(params: PlatformParams) -> Platform:
    """Derive the :class:`Platform` (joint coordinates, mass properties) from parameters.

    Parameters
    ----------
    params : PlatformParams
        Validated parameters (see :func:`stewart_model.params.load_params`).

    Returns
    -------
    Platform

    Notes
    -----
    Joints: eqs 1-11 (see module docstring for our reading). Mass properties:
    the exact composite of :mod:`stewart_model.inertia` (eqs 12-14 are only
    reported), or ``top_assembly.inertia_override``.
    """
    j = joint_construction(params)
    mp = top_assembly_mass_properties(params)
    return Platform(
        params=params,
        base_joints_world=_ro(j['base_joints_world']),
        top_joints_platform=_ro(j['top_joints_platform']),
        base_stub_ends_world=(None if j['base_stub_ends_world'] is None
                              else _ro(j['base_stub_ends_world'])),
        top_stub_ends_platform=(None if j['top_stub_ends_platform'] is None
                                else _ro(j['top_stub_ends_platform'])),
        ujoint_axes_platform=_ro(j['ujoint_axes_platform']),
        neutral_height_m=float(params.geometry.neutral_height_m),
        min_length_m=float(params.stroke.min_actuated_length_m),
        max_length_m=float(params.stroke.max_actuated_length_m),
        neutral_lengths_m=_ro(j['neutral_lengths_m']),
        base_angles_rad=None if j['base_angles_rad'] is None else _ro(j['base_angles_rad']),
        top_angles_rad=None if j['top_angles_rad'] is None else _ro(j['top_angles_rad']),
        mass_kg=float(mp.mass_kg),
        com_platform=_ro(mp.com_m),
        inertia_com_platform=_ro(mp.inertia_com_kg_m2),
        inertia_p_platform=_ro(mp.inertia_about(np.zeros(3))),
        lower_leg=params.legs.lower,
        upper_leg=params.legs.upper,
        joint_friction=params.joint_friction,
        actuator=params.actuator,
        gravity_m_s2=float(params.gravity_m_s2),
        per_leg=_leg_properties(params),
        encoder_offsets_m=_ro(as_per_leg(params.sensors.encoder_offset_m)),
    )
