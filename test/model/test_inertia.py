"""Mass properties: primitives, the exact frame composite, and paper eqs 12-14."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_model.inertia import (frame_layout, frame_mass_properties, frame_pieces,
                                   paper_frame_inertia, polygon_prism, solid_box, solid_cylinder,
                                   top_assembly_components)




def _mc_triangle_prism(tri, z0, z1, density, n=400_000, seed=7):
    rng = np.random.default_rng(seed)
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    xy = tri[0] + np.outer(u, tri[1] - tri[0]) + np.outer(v, tri[2] - tri[0])
    z = z0 + (z1 - z0) * rng.random(n)
    pts = np.column_stack([xy, z])
    e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
    mass = density * 0.5 * abs(e1[0] * e2[1] - e1[1] * e2[0]) * (z1 - z0)
    com = pts.mean(axis=0)
    d = pts - com
    inertia = mass * (np.eye(3) * np.mean(np.sum(d * d, axis=1)) - d.T @ d / n)
    return mass, com, inertia


def test_box_closed_form():
    mp = solid_box(12.0, (1.0, 2.0, 3.0))
    np.testing.assert_allclose(np.diag(mp.inertia_com_kg_m2), [13.0, 10.0, 5.0])


def test_rectangle_prism_equals_box():
    verts = np.array([[-0.5, -1.0], [0.5, -1.0], [0.5, 1.0], [-0.5, 1.0]]) + [0.3, -0.2]
    prism = polygon_prism(1000.0, verts, 0.1, 3.1)
    box = solid_box(1000.0 * 1 * 2 * 3, (1.0, 2.0, 3.0), (0.3, -0.2, 1.6))
    assert prism.mass_kg == pytest.approx(box.mass_kg)
    np.testing.assert_allclose(prism.com_m, box.com_m, atol=1e-12)
    np.testing.assert_allclose(prism.inertia_com_kg_m2, box.inertia_com_kg_m2, atol=1e-9)


def test_rotated_box_equals_rotated_prism():
    ang = 0.7
    c, s = math.cos(ang), math.sin(ang)
    rect = np.array([[-0.5, -0.1], [0.5, -0.1], [0.5, 0.1], [-0.5, 0.1]])
    verts = rect @ np.array([[c, s], [-s, c]])
    prism = polygon_prism(7850.0, verts[::-1], 0.0, 0.05)  # clockwise order on purpose
    box = solid_box(prism.mass_kg, (1.0, 0.2, 0.05), (0, 0, 0.025), yaw_rad=ang)
    np.testing.assert_allclose(prism.inertia_com_kg_m2, box.inertia_com_kg_m2, rtol=1e-10,
                               atol=1e-12)


def test_triangle_prism_vs_monte_carlo():
    tri = np.array([[0.2, 0.1], [0.5, 0.15], [0.25, 0.4]])
    prism = polygon_prism(2000.0, tri, -0.1, 0.3)
    m, com, inertia = _mc_triangle_prism(tri, -0.1, 0.3, 2000.0)
    assert prism.mass_kg == pytest.approx(m)
    np.testing.assert_allclose(prism.com_m, com, atol=2e-3)
    np.testing.assert_allclose(prism.inertia_com_kg_m2, inertia,
                               atol=0.01 * np.abs(inertia).max())


def test_cylinder_closed_form():
    mp = solid_cylinder(10.0, 0.5, 0.2)
    np.testing.assert_allclose(np.diag(mp.inertia_com_kg_m2),
                               [10 * (3 * 0.25 + 0.04) / 12] * 2 + [10 * 0.25 / 2])


def test_parallel_axis():
    mp = solid_box(2.0, (1.0, 1.0, 1.0), (1.0, 0.0, 0.0))
    np.testing.assert_allclose(mp.inertia_about(np.zeros(3)),
                               np.diag([2 / 6, 2 / 6 + 2, 2 / 6 + 2]))


@pytest.fixture(scope='module')
def layout():
    return frame_layout(0.7, math.radians(10.0), 0.12)


def test_frame_layout_derived(layout):
    assert layout.long_length_m == pytest.approx(2 * 0.7 * math.sin(math.radians(50)))
    assert layout.short_length_m == pytest.approx(2 * 0.7 * math.sin(math.radians(10)))
    assert layout.end_prism_length_m == pytest.approx(0.12 / math.sqrt(3))
    # Centre-line vertices are the top stub ends: consecutive distances alternate L_s, L_l.
    v = layout.vertices_xy_m
    sides = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
    np.testing.assert_allclose(sides, [layout.short_length_m, layout.long_length_m] * 3)


def test_frame_closes(layout):
    """Neighbouring bars share their mitre lines: the outer and inner corners coincide."""
    bars = frame_pieces(layout)
    long_bars, short_bars = bars[:3], bars[3:]
    # Bars in angular order: short(0), long(60), short(120), long(180), short(240), long(300).
    order = [short_bars[0], long_bars[0], short_bars[1], long_bars[1], short_bars[2], long_bars[2]]
    for k in range(6):
        a, b = order[k], order[(k + 1) % 6]
        end_a = a['triangle_plus']     # counter-clockwise end of bar k
        start_b = b['triangle_minus']  # clockwise end of bar k+1
        # inner corner (index 0 of each triangle) and outer tip coincide
        np.testing.assert_allclose(end_a[0], start_b[0], atol=1e-12)
        np.testing.assert_allclose(end_a[1], start_b[2], atol=1e-12)


def test_frame_mass_and_symmetry(layout):
    rho, a, c = 7850.0, 0.05, 0.12
    mp = frame_mass_properties(layout, rho, a, z_bottom_m=0.01)
    expected = rho * a * c * 3 * (layout.long_length_m + layout.short_length_m)
    assert mp.mass_kg == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(mp.com_m, [0, 0, 0.035], atol=1e-12)
    inertia = mp.inertia_com_kg_m2
    # Three-fold symmetry about z: I_x = I_y, no products of inertia.
    assert inertia[0, 0] == pytest.approx(inertia[1, 1], rel=1e-12)
    np.testing.assert_allclose(inertia - np.diag(np.diag(inertia)), 0.0, atol=1e-9)
    # Flat body: I_z = I_x + I_y - 2 * (out-of-plane part) and I_z < I_x + I_y.
    assert inertia[2, 2] < inertia[0, 0] + inertia[1, 1]


def test_frame_bar_vs_single_trapezoid(layout):
    """Rectangle + 2 triangles of one bar == the trapezoid as one polygon prism."""
    bar = frame_pieces(layout)[0]
    trap = np.array([bar['triangle_minus'][0], bar['triangle_plus'][0],
                     bar['triangle_plus'][1], bar['triangle_minus'][2]])
    whole = polygon_prism(7850.0, trap, 0.0, 0.05)
    parts = (polygon_prism(7850.0, bar['rectangle'], 0.0, 0.05)
             + polygon_prism(7850.0, bar['triangle_plus'], 0.0, 0.05)
             + polygon_prism(7850.0, bar['triangle_minus'], 0.0, 0.05))
    np.testing.assert_allclose(whole.inertia_com_kg_m2, parts.inertia_com_kg_m2, rtol=1e-10,
                               atol=1e-10)
    assert whole.mass_kg == pytest.approx(7850.0 * 0.05 * 0.12 * layout.long_length_m)


def test_top_assembly_symmetric(params, platform):
    comps = top_assembly_components(params)
    total = sum(c.mass_kg for c in comps.values())
    assert platform.mass_kg == pytest.approx(total)
    assert comps['disc'].mass_kg == pytest.approx(2700 * math.pi * 0.49 * 0.02)
    ip = platform.inertia_p_platform
    assert ip[0, 0] == pytest.approx(ip[1, 1], rel=1e-12)
    assert np.all(np.linalg.eigvalsh(platform.inertia_com_platform) > 0)


def test_paper_formula_is_literal(layout):
    """Eqs 12-14 evaluated literally with hand-computed terms for one input set."""
    Ml, Ms, Ll, Ls, a, b, c, rho, rt, ts = 2.0, 1.0, 1.0, 0.5, 0.1, 0.2, 0.3, 100.0, 0.7, 0.2
    out = paper_frame_inertia(Ml, Ms, Ll, Ls, a, b, c, rho, rt, ts)
    dl = c / 6 + rt * math.cos(math.pi / 3 - ts)
    ds = c / 6 + rt * math.cos(ts)
    ix = (Ml * (Ll**2 / 4 + c**2 / 4 - (b * c / (Ll + b))**2 / 12)
          + Ms * (Ls**2 / 4 + c**2 / 4 - (b * c / (Ls + b))**2 / 12)
          + 0.5 * a * b * c * rho * ((Ll + b)**2 + (Ls + c)**2) + 3 * Ml * dl**2 + 3 * Ms * ds**2)
    assert out[0] == pytest.approx(ix, rel=1e-14)
    assert out.shape == (3,)
    # The printed formula is not three-fold symmetric (I_xcf != I_ycf): a documented defect.
    assert abs(out[0] - out[1]) > 0.1 * out[0]
