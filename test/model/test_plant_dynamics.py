"""Tests of the forward dynamics / plant (stewart_model.plant_dynamics)."""

from __future__ import annotations


import numpy as np
import pytest
from scipy.integrate import solve_ivp

from support.dynamics_fixtures import heave_demand, make_platform, roll_demand
from stewart_model.actuator import motor_current
from stewart_model.dynamics import inverse_dynamics
from stewart_model.errors import InvalidInputError, ParameterError
from stewart_model.kinematics import inverse_kinematics, leg_lengths
from stewart_model.plant_dynamics import (PlantConfig, PlantModel, plant_acceleration,
                                          plant_energy)

FRICTIONLESS = {'joint_friction.spherical_m': 0.0, 'joint_friction.universal_m': 0.0,
                'actuator.screw_friction_coefficient': 0.0}


@pytest.fixture(scope='module')
def platform():
    return make_platform()


def _feedforward_currents(plat, pose, twist, accel):
    """Exact inverse dynamics -> actuator currents (no leg-spin term, as the plant)."""
    r = inverse_dynamics(plat, pose, twist, accel, 'exact')
    kin = inverse_kinematics(plat, pose, twist, accel)
    return motor_current(plat, r.axial_force_n, kin.length_rates_m_s,
                         kin.length_accels_m_s2).current_a


def _static_currents(plat, pose=np.zeros(6)):
    return _feedforward_currents(plat, pose, np.zeros(6), np.zeros(6))


def test_forward_inverts_inverse_dynamics(platform):
    """The plant's acceleration for the exact ID currents is the demanded one."""
    pose, twist, accel = heave_demand(np.array([0.3, 0.9, 1.6]))
    twist = twist + np.array([0.01, -0.02, 0.0, 0.03, 0.02, -0.01])     # exercise all axes
    cur = _feedforward_currents(platform, pose, twist, accel)
    res = plant_acceleration(platform, pose, twist, cur, PlantConfig(friction_passes=6))
    np.testing.assert_allclose(res['accel'], accel, atol=1e-9)
    ref = inverse_dynamics(platform, pose, twist, accel, 'exact').axial_force_n
    np.testing.assert_allclose(res['screw_force_n'], ref, rtol=1e-9, atol=1e-6)


def test_static_equilibrium_currents_hold_still(platform):
    plant = PlantModel(platform)
    cur = _static_currents(platform)
    for _ in range(1000):
        plant.step(cur)
    s = plant.state
    print(f'\n[plant] static hold 1 s: |pose| max {np.abs(s.pose).max():.3g}, '
          f'|twist| max {np.abs(s.twist).max():.3g}')
    assert np.abs(s.pose).max() < 1e-9
    assert np.abs(s.twist).max() < 1e-9


@pytest.mark.parametrize('demand', [heave_demand, roll_demand], ids=['heave', 'roll'])
def test_open_loop_feedforward_follows_the_demand(platform, demand):
    """Exact ID currents, open loop, starting on the trajectory (marginally stable)."""
    dt = 1e-3
    pose0, twist0, _ = demand(np.array([0.0]))
    plant = PlantModel(platform, pose=pose0[0], twist=twist0[0])
    t = 0.0
    for _ in range(1000):
        # currents at mid-step: the ZOH then matches the demand to O(dt^2)
        pose, twist, accel = demand(np.array([t + dt / 2]))
        plant.step(_feedforward_currents(platform, pose, twist, accel)[0], dt)
        t += dt
    pose_d, _, _ = demand(np.array([t]))
    err = plant.state.pose - pose_d[0]
    print(f'\n[plant] open-loop {demand.__name__} after 1 s: max |position err| '
          f'{np.abs(err[:3]).max() * 1e3:.3g} mm, max |angle err| '
          f'{np.degrees(np.abs(err[3:]).max()):.3g} deg; '
          f'err = {np.array2string(err, precision=3)}')
    assert np.abs(err[:3]).max() < 1e-3
    assert np.abs(err[3:]).max() < 1e-3


def test_energy_conserved_without_friction_damping_and_input():
    """Free motion between the stops: KE + PE (incl. rotor) constant.

    Gravity is balanced by constant currents at the start pose; with mu = 0 the
    constant screw forces F0 are conservative, potential -F0 . l.
    """
    plat = make_platform(**FRICTIONLESS)
    cur = _static_currents(plat)
    f0 = cur * plat.actuator.torque_constant_nm_per_a * 2 * np.pi / plat.actuator.screw_lead_m
    twist0 = np.array([0.01, -0.008, 0.015, 0.02, -0.015, 0.02])
    plant = PlantModel(plat, twist=twist0)

    def total(p):
        s = p.state
        return float(plant_energy(plat, s.pose, s.twist) - f0 @ leg_lengths(plat, s.pose))

    e0 = total(plant)
    drift = []
    for _ in range(1000):
        plant.step(cur)
        drift.append(total(plant) - e0)
    lengths = leg_lengths(plat, plant.state.pose)
    assert np.all((lengths > plat.min_length_m) & (lengths < plat.max_length_m))
    ke0 = float(plant_energy(plat, np.zeros(6), twist0) - plant_energy(plat, np.zeros(6),
                                                                        np.zeros(6)))
    print(f'\n[plant] energy drift over 1 s: {max(map(abs, drift)):.3g} J '
          f'(kinetic energy {ke0:.3g} J)')
    assert max(map(abs, drift)) < 1e-6 * ke0


def test_rk4_matches_solve_ivp(platform):
    """RK4 at 1 ms vs DOP853 (rtol 1e-10) with friction on, constant currents."""
    # small imbalance: the legs stay clear of the end stops (whose kink RK4 would see)
    cur = _static_currents(platform) + np.array([0.2, -0.1, 0.15, -0.2, 0.1, -0.15])
    plant = PlantModel(platform)
    x0 = plant.state_vector
    for _ in range(500):
        plant.step(cur)
    ref = solve_ivp(lambda t, x: plant.derivative(x, cur), (0.0, 0.5), x0, method='DOP853',
                    rtol=1e-10, atol=1e-12)
    err = plant.state_vector - ref.y[:, -1]
    moved = np.abs(ref.y[:6, -1]).max()
    print(f'\n[plant] RK4 1 ms vs solve_ivp over 0.5 s: max pose err {np.abs(err[:6]).max():.3g}'
          f' (motion {moved:.3g}), max twist err {np.abs(err[6:]).max():.3g}')
    assert moved > 1e-3
    assert np.abs(err[:6]).max() < 1e-8


def test_end_stops_hold_the_legs(platform):
    plant = PlantModel(platform)
    for _ in range(1500):                        # full current: drive every leg out
        plant.step(np.full(6, 30.0))
    out = plant.outputs()
    overshoot = out.lengths_m.max() - platform.max_length_m
    print(f'\n[plant] end-stop penetration at +30 A: {overshoot * 1e3:.3g} mm')
    assert 0.0 < overshoot < 3e-3
    assert np.all(out.end_stop_force_n <= 0.0)


def test_deterministic_and_outputs_consistent(platform):
    cur = _static_currents(platform) + 1.0
    a, b = PlantModel(platform), PlantModel(platform)
    for _ in range(50):
        a.step(cur)
        b.step(cur)
    np.testing.assert_array_equal(a.state_vector, b.state_vector)
    out = a.outputs()
    np.testing.assert_allclose(out.lengths_m, leg_lengths(platform, a.state.pose), atol=1e-15)
    assert out.time_s == pytest.approx(0.05)


def test_current_limit_applied_and_flagged(platform):
    res = plant_acceleration(platform, np.zeros(6), np.zeros(6), np.array([99.0, 0, 0, 0, 0, 0]))
    assert res['current_saturated'][0] and not res['current_saturated'][1:].any()
    assert res['currents_a'][0] == pytest.approx(platform.actuator.current_limit_a)


def test_bad_inputs_rejected(platform):
    plant = PlantModel(platform)
    with pytest.raises(InvalidInputError, match='currents_a'):
        plant.step(np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(ParameterError, match='substeps'):
        PlantConfig(substeps=0)


# ----------------------------------------------- fast paths (docs/PERFORMANCE.md)

def test_pose_rates_equal_twist_to_pose_rates():
    """The Euler-rate kernel of the compiled step against rotations' inverse rate map."""
    from stewart_model.kinematics import twist_to_pose_rates
    from stewart_model.plant_dynamics import euler_rates_kernel
    rng = np.random.default_rng(8)
    for _ in range(20):
        pose, twist = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
        rates = euler_rates_kernel(pose[4], pose[5], *twist[3:].tolist())
        np.testing.assert_allclose(rates, twist_to_pose_rates(pose, twist)[3:],
                                   rtol=1e-14, atol=1e-15)


def test_single_state_equals_batch_of_states(platform):
    rng = np.random.default_rng(6)
    pose = rng.uniform(-1, 1, (4, 6)) * [0.05, 0.05, 0.1, 0.1, 0.1, 0.1]
    twist = rng.uniform(-1, 1, (4, 6)) * [0.1, 0.1, 0.1, 0.2, 0.2, 0.2]
    cur = rng.uniform(-5, 25, (4, 6))
    batch = plant_acceleration(platform, pose, twist, cur)
    for i in range(4):
        one = plant_acceleration(platform, pose[i], twist[i], cur[i])
        for key in ('accel', 'screw_force_n', 'lengths_m', 'length_rates_m_s'):
            np.testing.assert_allclose(one[key], batch[key][i], rtol=1e-11, atol=1e-9,
                                       err_msg=key)


def test_kept_state_terms_do_not_change_the_trajectory(platform):
    """outputs() and the next step's first stage share the state terms: bitwise the same."""
    cur = _static_currents(platform) + np.array([1.0, -0.5, 0.3, 0.0, 0.2, -0.4])
    a, b = PlantModel(platform), PlantModel(platform)     # a reuses, b never does
    for _ in range(20):
        a.outputs()
        a.step(cur)
        b.step(cur)
    np.testing.assert_array_equal(a.state_vector, b.state_vector)
    np.testing.assert_allclose(a.outputs().accel,
                               plant_acceleration(platform, a.state.pose, a.state.twist,
                                                  cur)['accel'], rtol=1e-10, atol=1e-10)


def test_friction_passes_consistency_is_reported(platform, capsys):
    """Fixed-point passes of joint friction / screw sign: 3 (default) vs 2 vs 8."""
    pose, twist, accel = heave_demand(np.array([0.5]))
    twist = twist + np.array([0.02, -0.03, 0.0, 0.05, 0.04, -0.03])
    cur = _feedforward_currents(platform, pose, twist, accel)
    acc = {p: plant_acceleration(platform, pose[0], twist[0], cur[0],
                                 PlantConfig(friction_passes=p))['accel'] for p in (2, 3, 8)}
    e2 = np.abs(acc[2] - acc[8]).max()
    e3 = np.abs(acc[3] - acc[8]).max()
    with capsys.disabled():
        print(f'\n[plant] friction passes: |accel(2) - accel(8)| = {e2:.3g}, '
              f'|accel(3) - accel(8)| = {e3:.3g} (m/s^2, rad/s^2)')
    assert e3 < 1e-6 and e3 <= e2


def test_advance_with_outputs_equals_step_then_outputs(platform):
    """The step and the outputs at the new state in one compiled call (what the plant core
    runs) give the numbers of step() followed by outputs(), bit for bit."""
    cur = _static_currents(platform) + np.array([1.0, -0.5, 0.3, 0.0, 0.2, -0.4])
    a, b = PlantModel(platform), PlantModel(platform)
    for k in range(30):
        c = cur * (1.0 + 0.01 * k)
        a.advance(c, outputs=True)
        b.step(c)
        assert a.state_vector.tobytes() == b.state_vector.tobytes()
        assert a.output_array().tobytes() == b.output_array().tobytes()
        oa, ob = a.outputs(), b.outputs()
        assert oa.time_s == ob.time_s and oa.current_saturated.dtype == bool
        np.testing.assert_array_equal(oa.screw_force_n, ob.screw_force_n)
