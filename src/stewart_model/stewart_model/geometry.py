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

import math
from dataclasses import dataclass
from typing import Any, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from .errors import ParameterError
from .inertia import top_assembly_mass_properties
from .params import (ActuatorParams, GeometryParams, JointFrictionParams, LowerLegParams,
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


def joint_angles_rad(half_pair_angle_rad: float
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Angular positions of the base and top stub ends, paper eq 1.

    Parameters
    ----------
    half_pair_angle_rad : float
        ``theta_s`` [rad].

    Returns
    -------
    theta_b, theta_t : ndarray, shape (6,)
        Angles of ``b_i`` (world) and ``t_i`` (platform) [rad], leg index 0..5
        (paper 1..6). Base pairs are centred at 60, 180, 300 deg, top pairs at
        0, 120, 240 deg, each pair ``2 theta_s`` wide.
    """
    ts = half_pair_angle_rad
    i = np.arange(1, 7)
    odd = (i % 2) == 1
    third = math.pi / 3.0
    theta_b = np.where(odd, -(third - ts) + (i - 1) * third, third - ts + (i - 2) * third)
    theta_t = np.where(odd, -ts + (i - 1) * third, ts + (i - 2) * third)
    return theta_b, theta_t


def joint_positions(base_radius_m: float, top_radius_m: float, half_pair_angle_rad: float,
                    base_stub_m: float, top_stub_m: float, neutral_height_m: float
                    ) -> dict[str, NDArray[np.float64]]:
    """Stub ends and joint centres from the parametric layout (eqs 1-11).

    Returns
    -------
    dict
        ``base_stub_ends_world`` b_i, ``base_joints_world`` B_i,
        ``top_joints_platform`` T_i, ``top_stub_ends_platform`` t_i (all (6, 3) [m])
        and ``neutral_total_lengths_m`` L_i0 = |t_i0 - b_i| (6,) [m].

    Notes
    -----
    Eqs 6 and 9 place ``b_i`` and ``t_i``; ``B_i`` and ``T_i`` lie on the
    neutral segment at ``l^b`` and ``l^t`` from its ends (our reading of
    eqs 3-5, 7, 8; see the module docstring).
    """
    theta_b, theta_t = joint_angles_rad(half_pair_angle_rad)
    b = np.stack([base_radius_m * np.cos(theta_b), base_radius_m * np.sin(theta_b),
                  np.zeros(6)], axis=-1)
    t_p = np.stack([top_radius_m * np.cos(theta_t), top_radius_m * np.sin(theta_t),
                    np.zeros(6)], axis=-1)
    lift = np.array([0.0, 0.0, neutral_height_m])
    seg = t_p + lift - b
    total = np.linalg.norm(seg, axis=-1)
    u = seg / total[:, None]
    B = b + base_stub_m * u
    T_world0 = t_p + lift - top_stub_m * u
    return {
        'base_stub_ends_world': b,
        'base_joints_world': B,
        'top_joints_platform': T_world0 - lift,
        'top_stub_ends_platform': t_p,
        'neutral_total_lengths_m': total,
    }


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


def _stubs_m(g: GeometryParams) -> Tuple[float, float]:
    """Return the base and top stub lengths, required unless measured joints are given."""
    if g.base_stub_m is None or g.top_stub_m is None:
        raise ParameterError('geometry.base_stub_m / top_stub_m: missing required field '
                             '(needed unless measured joints are given).')
    return float(g.base_stub_m), float(g.top_stub_m)


def _joints(params: PlatformParams) -> dict:
    g = params.geometry
    out: dict[str, Any]
    ts = math.radians(g.half_pair_angle_deg)
    if g.base_joints_in_world_m is not None and g.top_joints_in_platform_m is not None:
        B = np.asarray(g.base_joints_in_world_m, dtype=float)
        T = np.asarray(g.top_joints_in_platform_m, dtype=float)
        out = {'base_joints_world': B, 'top_joints_platform': T,
               'base_stub_ends_world': None, 'top_stub_ends_platform': None,
               'base_angles_rad': None, 'top_angles_rad': None}
    else:
        base_stub_m, top_stub_m = _stubs_m(g)
        j = joint_positions(g.base_radius_m, g.top_radius_m, ts, base_stub_m, top_stub_m,
                            g.neutral_height_m)
        out = dict(j)
        out['base_angles_rad'], out['top_angles_rad'] = joint_angles_rad(ts)
    lift = np.array([0.0, 0.0, g.neutral_height_m])
    legs0 = out['top_joints_platform'] + lift - out['base_joints_world']
    out['neutral_lengths_m'] = np.linalg.norm(legs0, axis=-1)
    n0 = legs0 / out['neutral_lengths_m'][:, None]
    if g.ujoint_platform_axes_in_platform is not None:
        u = np.asarray(g.ujoint_platform_axes_in_platform, dtype=float)
    else:
        u = default_ujoint_axes(out['base_joints_world'], out['top_joints_platform'],
                                g.neutral_height_m)
    norms = np.linalg.norm(u, axis=-1)
    out['ujoint_axes_platform'] = u / np.where(norms > 0, norms, 1.0)[:, None]
    out['_ujoint_norms'] = norms
    out['_n0'] = n0
    return out


def default_ujoint_axes(base_joints_world: NDArray[np.float64],
                        top_joints_platform: NDArray[np.float64],
                        neutral_height_m: float) -> NDArray[np.float64]:
    """Default U-joint axes fixed in the platform, ``n0 x e_z`` (not normalised), (6, 3).

    Horizontal and perpendicular to the neutral leg ``n0``: the U-joint cross is then
    farthest from its singular configuration (axis along the leg). Not normalised: a
    file that stores these values explicitly (as-built and calibrated platforms keep the
    nominal hardware's axes) normalises them on load exactly as the default does.
    """
    legs0 = top_joints_platform + np.array([0.0, 0.0, neutral_height_m]) - base_joints_world
    n0 = legs0 / np.linalg.norm(legs0, axis=-1)[:, None]
    return np.cross(n0, np.array([0.0, 0.0, 1.0]))


def check_geometry_consistency(params: PlatformParams) -> None:
    """Run the checks that need the joint construction (called from params validation)."""
    g = params.geometry
    if g.base_joints_in_world_m is None:
        base_stub_m, top_stub_m = _stubs_m(g)
        j = joint_positions(g.base_radius_m, g.top_radius_m, math.radians(g.half_pair_angle_deg),
                            base_stub_m, top_stub_m, g.neutral_height_m)
        total = j['neutral_total_lengths_m']
        if base_stub_m + top_stub_m >= total.min():
            raise ParameterError(
                f'geometry.base_stub_m + geometry.top_stub_m: must be < the neutral total leg '
                f'length {total.min():.6g} m, got {base_stub_m + top_stub_m!r}.')
    j = _joints(params)
    for k, nrm in enumerate(j['_ujoint_norms']):
        if not nrm > 1e-9:
            raise ParameterError(f'geometry.ujoint_platform_axes_in_platform[{k}]: '
                                 'must be a non-zero vector.')
    cosines = np.abs(np.sum(j['ujoint_axes_platform'] * j['_n0'], axis=-1))
    for k, c in enumerate(cosines):
        if c > math.cos(math.radians(10.0)):
            raise ParameterError(f'geometry.ujoint_platform_axes_in_platform[{k}]: must be at '
                                 f'least 10 deg away from the neutral leg direction, got '
                                 f'{math.degrees(math.acos(min(1.0, c))):.3g} deg.')
    s = params.stroke
    for k, l0 in enumerate(j['neutral_lengths_m']):
        if not s.min_actuated_length_m <= l0 <= s.max_actuated_length_m:
            raise ParameterError(
                f'stroke: neutral actuated length of leg {k} ({l0:.6g} m) must lie in '
                f'[stroke.min_actuated_length_m, stroke.max_actuated_length_m] = '
                f'[{s.min_actuated_length_m!r}, {s.max_actuated_length_m!r}] m.')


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
    j = _joints(params)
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
