"""The joints of the mechanism from its parameters: stub ends, joint positions, U-joint axes.

Below both :mod:`.params` (whose validation runs :func:`check_geometry_consistency`) and
:mod:`.geometry` (which builds the :class:`~stewart_model.geometry.Platform` from these), so
neither imports the other in a circle; it reads the parameters' fields only. Its functions take
a :class:`~stewart_model.params.PlatformParams` (``GeometryParams`` for :func:`stub_lengths_m`),
typed ``Any`` here: importing :mod:`.params`, even for annotations only, would close the circle
(``test/ws/test_import_cycles.py`` counts ``TYPE_CHECKING`` imports too).
"""

from __future__ import annotations

import math
from typing import Any, Tuple

import numpy as np
from numpy.typing import NDArray

from .errors import ParameterError


__all__ = ['joint_angles_rad', 'joint_positions', 'default_ujoint_axes',
           'check_geometry_consistency']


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


def stub_lengths_m(g: Any) -> Tuple[float, float]:
    """Return the base and top stub lengths, required unless measured joints are given."""
    if g.base_stub_m is None or g.top_stub_m is None:
        raise ParameterError('geometry.base_stub_m / top_stub_m: missing required field '
                             '(needed unless measured joints are given).')
    return float(g.base_stub_m), float(g.top_stub_m)


def joint_construction(params: Any) -> dict:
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
        base_stub_m, top_stub_m = stub_lengths_m(g)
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


def check_geometry_consistency(params: Any) -> None:
    """Run the checks that need the joint construction (called from params validation)."""
    g = params.geometry
    if g.base_joints_in_world_m is None:
        base_stub_m, top_stub_m = stub_lengths_m(g)
        j = joint_positions(g.base_radius_m, g.top_radius_m, math.radians(g.half_pair_angle_deg),
                            base_stub_m, top_stub_m, g.neutral_height_m)
        total = j['neutral_total_lengths_m']
        if base_stub_m + top_stub_m >= total.min():
            raise ParameterError(
                f'geometry.base_stub_m + geometry.top_stub_m: must be < the neutral total leg '
                f'length {total.min():.6g} m, got {base_stub_m + top_stub_m!r}.')
    j = joint_construction(params)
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

