"""Coulomb friction at velocity reversals: no chatter in the closed loop (roll demand).

Chatter would show as the joint and screw velocities switching sign back and forth around a
reversal. The demanded roll sine reverses once per half cycle, so each leg's screw velocity and
each leg's swing rate must cross zero exactly as often as the demand's do. The regularised sign
(docs/PLANT.md) is what makes this hold: with the regularisation velocities set to 1e-9 the
same run gives 3 screw-velocity crossings on legs 1 and 2 where the demand has 2 (checked by
hand when this test was written), so the count detects chatter.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_control.controller import Controller, ControllerConfig, Demand, LegMeasurement
from stewart_model import default_platform, inverse_kinematics
from stewart_sim.plant.core import PlantCore, SensorConfig
from stewart_sim.trajectory.profiles import make_profile


def zero_crossings(x: np.ndarray, dead_band: float) -> int:
    """Sign changes of x, ignoring excursions smaller than dead_band (numerical zero)."""
    signs = np.sign(np.where(np.abs(x) < dead_band, 0.0, x))
    signs = signs[signs != 0]
    return int(np.count_nonzero(np.diff(signs)))


@pytest.mark.slow
def test_roll_reversal_without_chatter() -> None:
    platform = default_platform()
    plant = PlantCore(platform, sensor=SensorConfig(encoder_counts_per_rev=0))
    ctrl = Controller(platform, ControllerConfig.from_params(platform.params))
    # 13 deg at 0.5 Hz with a half-cycle smooth ramp: the roll rate reverses within 1.6 s.
    profile = make_profile('sine', dof='roll', amplitude=math.radians(13.0), frequency_hz=0.5,
                           cycles=2.0, ramp_cycles=0.5, smooth_start=True)
    dt = plant.dt_s
    n = int(1.6 / dt)
    true_rate, true_swing, dem_rate, dem_swing = [], [], [], []
    for k in range(n):
        pose, twist, accel = profile.sample(k * dt)
        m = plant.measurement
        cmd = ctrl.step(k * dt, Demand(pose, twist, accel),
                        LegMeasurement(m.length_m, m.velocity_m_s, m.force_n))
        plant.step(np.asarray(cmd.total_a))
        out = plant.outputs
        kin = inverse_kinematics(platform, out.pose, out.twist)
        dkin = inverse_kinematics(platform, *profile.sample((k + 1) * dt)[:2])
        true_rate.append(out.length_rates_m_s)
        dem_rate.append(dkin.length_rates_m_s)
        # swing of each leg about its U-joint's platform axis (the dominant friction axis)
        true_swing.append(np.einsum('ij,ij->i', kin.leg_angular_velocity_world,
                                    kin.ujoint_axes_world))
        dem_swing.append(np.einsum('ij,ij->i', dkin.leg_angular_velocity_world,
                                   dkin.ujoint_axes_world))
    true_rate, dem_rate = np.array(true_rate), np.array(dem_rate)
    true_swing, dem_swing = np.array(true_swing), np.array(dem_swing)
    for leg in range(6):
        expected = zero_crossings(dem_rate[:, leg], 1e-6)
        assert expected >= 1  # the window holds a reversal of every leg
        assert zero_crossings(true_rate[:, leg], 1e-6) == expected, f'leg {leg + 1} screw'
        expected = zero_crossings(dem_swing[:, leg], 1e-5)
        assert zero_crossings(true_swing[:, leg], 1e-5) == expected, f'leg {leg + 1} swing'


def test_crossing_counter_sees_chatter() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    clean = np.cos(2 * np.pi * 0.5 * t)
    chatter = clean + 0.01 * np.sign(np.sin(2 * np.pi * 500 * t)) * (np.abs(clean) < 0.02)
    assert zero_crossings(clean, 1e-6) == 1
    assert zero_crossings(chatter, 1e-6) > 3
