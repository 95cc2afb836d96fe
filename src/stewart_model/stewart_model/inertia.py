"""Mass properties of the top assembly (paper section 2, eqs 12-14).

Two independent computations of the frame inertia live here:

* :func:`paper_frame_inertia` - eqs 12-14 implemented literally, as printed;
* :func:`frame_mass_properties` - the same solids (three long and three short
  mitred bars, each a rectangular bar with two right-triangular end prisms) as a
  composite of primitive solids with the parallel-axis theorem.

The model uses the exact composite (:func:`top_assembly_mass_properties`); the
discrepancy is reported in ``docs/MODEL.md``.

Frame construction (documented choice; the paper's figure 1 is not available)
-----------------------------------------------------------------------------
The centre line of the bars is the semi-regular hexagon whose vertices are the
plan positions of the top stub ends ``t_i`` (radius ``r_t``, angles of eq 1).
Its interior angles are all 120 deg; the short sides join the two joints of a
pair (length ``L_s = 2 r_t sin(theta_s)``, centred at 0, 120, 240 deg at
distance ``r_t cos(theta_s)``), the long sides join neighbouring pairs
(``L_l = 2 r_t sin(60 deg - theta_s)``, centred at 60, 180, 300 deg at distance
``r_t cos(60 deg - theta_s)``). Each bar, width ``c`` centred on that line and
thickness ``a``, is mitred along the corner bisectors, so it is a trapezoid in
plan of mean length ``L``: a rectangle of length ``L - b`` plus two right
triangles with legs ``c`` and ``b = c tan(30 deg)`` at its ends. This is the
only end-prism length ``b`` for which neighbouring bars close on each other.
The frame lies on top of the disc (``t_p/2 <= z <= t_p/2 + a`` in the platform
frame), the payload box on top of the frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import PlatformParams

__all__ = [
    'MassProperties',
    'FrameLayout',
    'solid_box',
    'solid_cylinder',
    'polygon_prism',
    'frame_layout',
    'frame_pieces',
    'frame_mass_properties',
    'paper_frame_inertia',
    'top_assembly_components',
    'top_assembly_mass_properties',
]


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Mass, centre of mass and inertia about the centre of mass, in one frame.

    Attributes
    ----------
    mass_kg : float
    com_m : ndarray, shape (3,)
        Centre of mass [m].
    inertia_com_kg_m2 : ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, axes of the frame [kg m^2].
    """

    mass_kg: float
    com_m: NDArray[np.float64]
    inertia_com_kg_m2: NDArray[np.float64]

    def inertia_about(self, point_m: ArrayLike) -> NDArray[np.float64]:
        """Inertia tensor about ``point_m`` (parallel-axis theorem) [kg m^2]."""
        d = self.com_m - np.asarray(point_m, dtype=float)
        return self.inertia_com_kg_m2 + self.mass_kg * (np.dot(d, d) * np.eye(3) - np.outer(d, d))

    def rotated_z(self, angle_rad: float) -> 'MassProperties':
        """Return the same body rotated by ``angle_rad`` about the frame's z axis."""
        c, s = math.cos(angle_rad), math.sin(angle_rad)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return MassProperties(self.mass_kg, Rz @ self.com_m, Rz @ self.inertia_com_kg_m2 @ Rz.T)

    def __add__(self, other: 'MassProperties') -> 'MassProperties':
        m = self.mass_kg + other.mass_kg
        if m == 0.0:
            return MassProperties(0.0, np.zeros(3), np.zeros((3, 3)))
        com = (self.mass_kg * self.com_m + other.mass_kg * other.com_m) / m
        return MassProperties(m, com, self.inertia_about(com) + other.inertia_about(com))


def _sum(parts: Sequence[MassProperties]) -> MassProperties:
    total = MassProperties(0.0, np.zeros(3), np.zeros((3, 3)))
    for p in parts:
        total = total + p
    return total


def solid_box(mass_kg: float, size_m: ArrayLike, center_m: ArrayLike = (0.0, 0.0, 0.0),
              yaw_rad: float = 0.0) -> MassProperties:
    """Homogeneous box with sides ``size_m = (sx, sy, sz)``, rotated ``yaw_rad`` about z.

    Notes
    -----
    ``I_xx = m (sy^2 + sz^2) / 12`` and cyclic, about the centroid.
    """
    sx, sy, sz = (float(v) for v in np.asarray(size_m, dtype=float))
    inertia = mass_kg / 12.0 * np.diag([sy * sy + sz * sz, sx * sx + sz * sz, sx * sx + sy * sy])
    body = MassProperties(float(mass_kg), np.zeros(3), inertia).rotated_z(yaw_rad)
    return MassProperties(body.mass_kg, np.asarray(center_m, dtype=float), body.inertia_com_kg_m2)


def solid_cylinder(mass_kg: float, radius_m: float, height_m: float,
                   center_m: ArrayLike = (0.0, 0.0, 0.0)) -> MassProperties:
    """Homogeneous cylinder (disc) with its axis along z.

    Notes
    -----
    ``I_zz = m r^2 / 2``, ``I_xx = I_yy = m (3 r^2 + h^2) / 12``.
    """
    ixx = mass_kg * (3.0 * radius_m ** 2 + height_m ** 2) / 12.0
    return MassProperties(float(mass_kg), np.asarray(center_m, dtype=float),
                          np.diag([ixx, ixx, 0.5 * mass_kg * radius_m ** 2]))


def polygon_prism(density_kg_m3: float, vertices_xy_m: ArrayLike, z_bottom_m: float,
                  z_top_m: float) -> MassProperties:
    """Homogeneous right prism of a simple polygon extruded along z.

    Parameters
    ----------
    density_kg_m3 : float
    vertices_xy_m : array_like, shape (k, 2)
        Polygon vertices in order (either orientation) [m].
    z_bottom_m, z_top_m : float
        Extent along z [m].

    Notes
    -----
    Fan triangulation from vertex 0 with signed areas; for a triangle with
    vertices ``p_j`` the area moments are ``int x^2 dA = A/12 (sum x_j^2 + (sum x_j)^2)``
    and ``int x y dA = A/12 (sum x_j y_j + sum x_j sum y_j)``.
    """
    v = np.asarray(vertices_xy_m, dtype=float)
    h = float(z_top_m - z_bottom_m)
    area = 0.0
    first = np.zeros(2)
    second = np.zeros((2, 2))  # int [x, y]^T [x, y] dA
    for j in range(1, len(v) - 1):
        tri = np.stack([v[0], v[j], v[j + 1]])
        e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
        a = 0.5 * (e1[0] * e2[1] - e1[1] * e2[0])
        s = tri.sum(axis=0)
        area += a
        first += a * s / 3.0
        second += a / 12.0 * (tri.T @ tri + np.outer(s, s))
    if area < 0.0:  # clockwise polygon: every moment flips sign
        area, first, second = -area, -first, -second
    mass = density_kg_m3 * area * h
    c_xy = first / area
    zc = 0.5 * (z_bottom_m + z_top_m)
    # Central second moments of area, then of volume.
    sxx = second[0, 0] - area * c_xy[0] ** 2
    syy = second[1, 1] - area * c_xy[1] ** 2
    sxy = second[0, 1] - area * c_xy[0] * c_xy[1]
    x2, y2, xy = density_kg_m3 * h * sxx, density_kg_m3 * h * syy, density_kg_m3 * h * sxy
    z2 = mass * h * h / 12.0
    inertia = np.array([[y2 + z2, -xy, 0.0], [-xy, x2 + z2, 0.0], [0.0, 0.0, x2 + y2]])
    return MassProperties(mass, np.array([c_xy[0], c_xy[1], zc]), inertia)


@dataclass(frozen=True, eq=False)
class FrameLayout:
    """Plan layout of the hexagonal frame derived from r_t, theta_s and c.

    Attributes
    ----------
    long_length_m, short_length_m : float
        ``L_l``, ``L_s``: mean (centre-line) lengths of the long and short bars [m].
    end_prism_length_m : float
        ``b = c tan(30 deg)``: length along the bar of each triangular end prism [m].
    long_distance_m, short_distance_m : float
        Distance from the platform axis to the centre line of each bar [m].
    long_angles_rad, short_angles_rad : ndarray, shape (3,)
        Directions of the outward normals of the long and short bars [rad].
    vertices_xy_m : ndarray, shape (6, 2)
        Hexagon vertices (the top joint plan positions), counter-clockwise [m].
    """

    long_length_m: float
    short_length_m: float
    end_prism_length_m: float
    width_m: float
    long_distance_m: float
    short_distance_m: float
    long_angles_rad: NDArray[np.float64]
    short_angles_rad: NDArray[np.float64]
    vertices_xy_m: NDArray[np.float64]


def frame_layout(top_radius_m: float, half_pair_angle_rad: float, width_m: float) -> FrameLayout:
    """Derive the frame's bar lengths and positions (see module docstring)."""
    ts = half_pair_angle_rad
    third = math.pi / 3.0
    angles = np.array([-ts, ts, 2 * third - ts, 2 * third + ts, 4 * third - ts, 4 * third + ts])
    verts = top_radius_m * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return FrameLayout(
        long_length_m=2.0 * top_radius_m * math.sin(third - ts),
        short_length_m=2.0 * top_radius_m * math.sin(ts),
        end_prism_length_m=width_m * math.tan(math.pi / 6.0),
        width_m=width_m,
        long_distance_m=top_radius_m * math.cos(third - ts),
        short_distance_m=top_radius_m * math.cos(ts),
        long_angles_rad=np.array([1.0, 3.0, 5.0]) * third,
        short_angles_rad=np.array([0.0, 2.0, 4.0]) * third,
        vertices_xy_m=verts)


def _bar_outline(length_m: float, b_m: float, width_m: float, distance_m: float,
                 normal_angle_rad: float) -> Dict[str, NDArray[np.float64]]:
    """Plan polygons of one mitred bar: its rectangle and two end triangles (world xy)."""
    hi, ho, hw = 0.5 * (length_m - b_m), 0.5 * (length_m + b_m), 0.5 * width_m
    local = {  # x along the bar, y outward; inner edge at y = -c/2 is the short one
        'rectangle': np.array([[-hi, -hw], [hi, -hw], [hi, hw], [-hi, hw]]),
        'triangle_plus': np.array([[hi, -hw], [ho, hw], [hi, hw]]),
        'triangle_minus': np.array([[-hi, -hw], [-hi, hw], [-ho, hw]]),
    }
    c, s = math.cos(normal_angle_rad), math.sin(normal_angle_rad)
    t_dir, n_dir = np.array([-s, c]), np.array([c, s])
    return {k: distance_m * n_dir + p[:, :1] * t_dir + p[:, 1:] * n_dir for k, p in local.items()}


def frame_pieces(layout: FrameLayout) -> Tuple[Dict[str, NDArray[np.float64]], ...]:
    """Plan polygons of the six bars (long bars first), each as rectangle + triangles."""
    bars = [_bar_outline(layout.long_length_m, layout.end_prism_length_m, layout.width_m,
                         layout.long_distance_m, a) for a in layout.long_angles_rad]
    bars += [_bar_outline(layout.short_length_m, layout.end_prism_length_m, layout.width_m,
                          layout.short_distance_m, a) for a in layout.short_angles_rad]
    return tuple(bars)


def frame_mass_properties(layout: FrameLayout, density_kg_m3: float, thickness_m: float,
                          z_bottom_m: float = 0.0) -> MassProperties:
    """Exact mass properties of the frame as a composite of primitive solids.

    Each bar is a :func:`solid_box` (closed form, rotated to the bar's direction)
    plus two right-triangular :func:`polygon_prism` end pieces, combined with the
    parallel-axis theorem. Platform frame; the frame spans
    ``z_bottom_m <= z <= z_bottom_m + thickness_m``.
    """
    parts = []
    zc = z_bottom_m + 0.5 * thickness_m
    b, c = layout.end_prism_length_m, layout.width_m
    for length, dist, angles in ((layout.long_length_m, layout.long_distance_m,
                                  layout.long_angles_rad),
                                 (layout.short_length_m, layout.short_distance_m,
                                  layout.short_angles_rad)):
        for ang in angles:
            rect_len = length - b
            m_rect = density_kg_m3 * rect_len * c * thickness_m
            center = (dist * math.cos(ang), dist * math.sin(ang), zc)
            # The box's local x runs along the bar, i.e. the normal angle + 90 deg.
            parts.append(solid_box(m_rect, (rect_len, c, thickness_m), center,
                                   yaw_rad=ang + 0.5 * math.pi))
            poly = _bar_outline(length, b, c, dist, ang)
            for key in ('triangle_plus', 'triangle_minus'):
                parts.append(polygon_prism(density_kg_m3, poly[key], z_bottom_m,
                                           z_bottom_m + thickness_m))
    return _sum(parts)


def paper_frame_inertia(long_mass_kg: float, short_mass_kg: float, long_length_m: float,
                        short_length_m: float, thickness_m: float, end_prism_length_m: float,
                        width_m: float, density_kg_m3: float, top_radius_m: float,
                        half_pair_angle_rad: float) -> NDArray[np.float64]:
    """Frame inertia about its centroid as printed in the paper, eqs 12-14.

    Parameters
    ----------
    long_mass_kg, short_mass_kg : float
        ``M_l``, ``M_s`` [kg].
    long_length_m, short_length_m : float
        ``L_l``, ``L_s`` [m].
    thickness_m, end_prism_length_m, width_m : float
        ``a``, ``b``, ``c`` [m].
    density_kg_m3 : float
        ``rho``.
    top_radius_m, half_pair_angle_rad : float
        ``r_t`` [m], ``theta_s`` [rad].

    Returns
    -------
    ndarray, shape (3,)
        ``(I_xcf, I_ycf, I_zcf)`` [kg m^2].

    Notes
    -----
    Implemented literally, including terms that are not dimensionally or
    geometrically consistent (e.g. ``(L_s + c)^2`` in eq 12, a single
    ``1/6 abc rho`` term standing for the long bars in eq 13, ``I_ycf != I_xcf``
    for a three-fold symmetric body). See docs/MODEL.md for the comparison.
    """
    Ml, Ms, Ll, Ls = long_mass_kg, short_mass_kg, long_length_m, short_length_m
    a, b, c, rho, rt, ts = (thickness_m, end_prism_length_m, width_m, density_kg_m3,
                            top_radius_m, half_pair_angle_rad)
    d_l = c / 6.0 + rt * math.cos(math.pi / 3.0 - ts)
    d_s = c / 6.0 + rt * math.cos(ts)
    qb_l = (b * c / (Ll + b)) ** 2
    qb_s = (b * c / (Ls + b)) ** 2
    i_x = (Ml * (Ll ** 2 / 4 + c ** 2 / 4 - qb_l / 12)
           + Ms * (Ls ** 2 / 4 + c ** 2 / 4 - qb_s / 12)
           + 0.5 * a * b * c * rho * ((Ll + b) ** 2 + (Ls + c) ** 2)
           + 3 * Ml * d_l ** 2 + 3 * Ms * d_s ** 2)
    i_y = (Ml * (5 / 24 * a ** 2 + Ll ** 2 / 12 + c ** 2 / 8 - qb_l / 24)
           + Ms * (5 / 24 * a ** 2 + Ls ** 2 / 12 + c ** 2 / 8 - qb_s / 24)
           + 1 / 6 * a * b * c * rho * ((Ll + d_l) * math.sin(math.pi / 3)) ** 2
           + 3 * Ms * (d_s * math.cos(math.pi / 6)) ** 2)
    i_z = (Ml * (5 / 24 * a ** 2 + Ll ** 2 / 8 + c ** 2 / 12 - qb_l / 36)
           + Ms * (5 / 24 * a ** 2 + Ls ** 2 / 12 + c ** 2 / 8 - qb_s / 36)
           + 1 / 4 * a * b * c * rho * ((Ll + d_l) * math.cos(math.pi / 3)) ** 2
           + 3 * Ms * (d_s * math.sin(math.pi / 6)) ** 2)
    return np.array([i_x, i_y, i_z])


def top_assembly_components(params: PlatformParams) -> Dict[str, MassProperties]:
    """Disc, frame and payload mass properties in the platform frame (origin p)."""
    g, ta = params.geometry, params.top_assembly
    rt = g.top_radius_m
    tp = ta.disc.thickness_m
    disc_mass = ta.disc.density_kg_m3 * math.pi * rt ** 2 * tp
    layout = frame_layout(rt, math.radians(g.half_pair_angle_deg), ta.frame.width_m)
    pl = ta.payload
    return {
        'disc': solid_cylinder(disc_mass, rt, tp),
        'frame': frame_mass_properties(layout, ta.frame.density_kg_m3, ta.frame.thickness_m,
                                       z_bottom_m=0.5 * tp),
        'payload': solid_box(pl.mass_kg, (pl.size_x_m, pl.size_y_m, pl.size_z_m),
                             (pl.centroid_x_m, pl.centroid_y_m, pl.centroid_height_m)),
    }


def top_assembly_mass_properties(params: PlatformParams) -> MassProperties:
    """Mass properties of the rigid top assembly with payload, platform frame.

    Uses ``top_assembly.inertia_override`` when given, else the exact composite
    of :func:`top_assembly_components`.
    """
    ov = params.top_assembly.inertia_override
    if ov is not None:
        inertia = np.asarray(ov.inertia_about_com_kg_m2, dtype=float)
        return MassProperties(ov.mass_kg, np.asarray(ov.com_in_platform_m, dtype=float),
                              0.5 * (inertia + inertia.T))
    return _sum(list(top_assembly_components(params).values()))
