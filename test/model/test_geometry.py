"""Joint geometry (paper eqs 1-11) and the Platform bundle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_model import jacobian_condition_number, joint_angles_rad, joint_positions


def test_eq1_pair_centres():
    tb, tt = joint_angles_rad(math.radians(10.0))
    np.testing.assert_allclose(np.degrees(tb), [-50, 50, 70, 170, 190, 290])
    np.testing.assert_allclose(np.degrees(tt), [-10, 10, 110, 130, 230, 250])
    # Base pairs (legs 1-2, 3-4, 5-0 in code) centred at 60, 180, 300 deg; top at 0, 120, 240.
    base_centres = np.degrees(0.5 * (tb[[1, 3, 5]] + tb[[2, 4, 0]] + np.array([0, 0, 2 * np.pi])))
    np.testing.assert_allclose(base_centres % 360, [60, 180, 300])
    top_centres = np.degrees(0.5 * (tt[[0, 2, 4]] + tt[[1, 3, 5]]))
    np.testing.assert_allclose(top_centres % 360, [0, 120, 240])


def test_joints_on_neutral_segment(platform, params):
    g = params.geometry
    b = platform.base_stub_ends_world
    t0 = platform.top_stub_ends_platform + [0, 0, g.neutral_height_m]
    T0 = platform.top_joints_platform + [0, 0, g.neutral_height_m]
    B = platform.base_joints_world
    # eqs 10, 11: stub lengths.
    np.testing.assert_allclose(np.linalg.norm(B - b, axis=1), g.base_stub_m, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(t0 - T0, axis=1), g.top_stub_m, rtol=1e-12)
    # eq 2: L = l^t + l^b + l^a along a straight neutral leg.
    total = np.linalg.norm(t0 - b, axis=1)
    np.testing.assert_allclose(total, g.base_stub_m + g.top_stub_m + platform.neutral_lengths_m,
                               rtol=1e-12)
    # eqs 7, 8: joint heights z_p0 l^b / L0 and -z_p0 l^t / L0.
    np.testing.assert_allclose(B[:, 2], g.neutral_height_m * g.base_stub_m / total)
    np.testing.assert_allclose(platform.top_joints_platform[:, 2],
                               -g.neutral_height_m * g.top_stub_m / total)
    # eqs 6, 9: stub ends on their circles.
    np.testing.assert_allclose(np.linalg.norm(b[:, :2], axis=1), g.base_radius_m)
    np.testing.assert_allclose(np.linalg.norm(platform.top_stub_ends_platform[:, :2], axis=1),
                               g.top_radius_m)


def test_neutral_numbers(platform):
    # PARAMETERS.md: neutral total leg ~1.19 m, elevation ~57 deg, condition ~2.3.
    total = platform.neutral_lengths_m + 0.18
    np.testing.assert_allclose(total, 1.1906, atol=5e-4)
    d = platform.top_joints_platform + [0, 0, platform.neutral_height_m] \
        - platform.base_joints_world
    elevation = np.degrees(np.arcsin(d[:, 2] / np.linalg.norm(d, axis=1)))
    np.testing.assert_allclose(elevation, 57.1, atol=0.5)
    assert jacobian_condition_number(platform, np.zeros(6)) == pytest.approx(2.25, abs=0.06)


def test_three_fold_symmetry(platform):
    c, s = math.cos(2 * math.pi / 3), math.sin(2 * math.pi / 3)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    B, T = platform.base_joints_world, platform.top_joints_platform
    np.testing.assert_allclose(B[[2, 3, 4, 5, 0, 1]], B @ Rz.T, atol=1e-12)
    np.testing.assert_allclose(T[[2, 3, 4, 5, 0, 1]], T @ Rz.T, atol=1e-12)


def test_ujoint_axes_default(platform):
    u = platform.ujoint_axes_platform
    d = platform.top_joints_platform + [0, 0, platform.neutral_height_m] \
        - platform.base_joints_world
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
    np.testing.assert_allclose(np.sum(u * d, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(u[:, 2], 0.0, atol=1e-15)


def test_platform_arrays_read_only(platform):
    with pytest.raises(ValueError):
        platform.base_joints_world[0, 0] = 1.0


def test_mass_properties_present(platform):
    assert 700 < platform.mass_kg < 850
    assert platform.inertia_p_platform.shape == (3, 3)
    np.testing.assert_allclose(platform.com_platform[:2], 0.0, atol=1e-12)


def test_joint_positions_zero_stubs():
    j = joint_positions(1.0, 0.7, math.radians(10), 0.0, 0.0, 1.0)
    np.testing.assert_allclose(j['base_joints_world'], j['base_stub_ends_world'])
    np.testing.assert_allclose(j['top_joints_platform'], j['top_stub_ends_platform'])
