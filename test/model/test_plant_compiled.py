"""The compiled plant step (stewart_model._compiled) against the interpreted reference path.

Both paths run the same kernels; the compiled glue (matrix assembly, 6x6 LU, RK4) is written
separately, so these tests hold it to the interpreted path to rounding on states that exercise
every term: general poses and twists, friction on and off, currents at and beyond the limit,
legs beyond the stroke (end stops), several substeps.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynamics_fixtures import make_platform, roll_demand
from stewart_model import _compiled
from stewart_model.errors import ParameterError
from stewart_model.plant_dynamics import PlantConfig, PlantModel

FRICTIONLESS = {'joint_friction.spherical_m': 0.0, 'joint_friction.universal_m': 0.0,
                'actuator.screw_friction_coefficient': 0.0}


@pytest.fixture(scope='module')
def platform():
    return make_platform()


def _states(rng, n, scale=1.0):
    pose = rng.uniform(-1, 1, (n, 6)) * np.array([0.05, 0.05, 0.15, 0.12, 0.12, 0.12]) * scale
    twist = rng.uniform(-1, 1, (n, 6)) * np.array([0.2, 0.2, 0.3, 0.4, 0.4, 0.4])
    return np.concatenate([pose, twist], axis=1)


@pytest.mark.parametrize('overrides', [{}, FRICTIONLESS], ids=['friction', 'frictionless'])
def test_evaluate_equals_interpreted_derivative(overrides):
    plat = make_platform(**overrides)
    model = PlantModel(plat, config=PlantConfig(backend='python'))
    legs, consts = _compiled.pack_constants(plat, model.config)
    rng = np.random.default_rng(11)
    for x in _states(rng, 40):
        cur = rng.uniform(-30, 30, 6)
        xdot, f_screw, f_stop, l, ldot, ok = _compiled.evaluate(x, cur, legs, consts)
        ref_xdot, ref_screw, ref_stop, st = model._derivative(x, cur)
        assert ok
        np.testing.assert_allclose(xdot, ref_xdot, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f_screw, ref_screw, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(f_stop, ref_stop, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(l, st.l, rtol=0, atol=1e-15)
        np.testing.assert_allclose(ldot, st.ldot, rtol=0, atol=1e-15)


def test_end_stops_equal_when_legs_are_beyond_the_stroke(platform):
    """Poses far out so that some legs are past a stop: the stop forces agree and act."""
    model = PlantModel(platform, config=PlantConfig(backend='python'))
    legs, consts = _compiled.pack_constants(platform, model.config)
    rng = np.random.default_rng(12)
    active = 0
    for x in _states(rng, 60, scale=4.0):
        try:
            ref = model._derivative(x, np.zeros(6))
        except Exception:                  # past a singularity: nothing to compare
            continue
        out = _compiled.evaluate(x, np.zeros(6), legs, consts)
        np.testing.assert_allclose(out[2], ref[2], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(out[0], ref[0], rtol=1e-10, atol=1e-9)
        active += int(np.any(ref[2] != 0.0))
    assert active >= 5


@pytest.mark.parametrize('substeps', [1, 3])
def test_compiled_trajectory_equals_interpreted(platform, substeps):
    """0.3 s of a +-13 deg roll under (inexact) feedforward currents, both backends."""
    from stewart_model.actuator import motor_current
    from stewart_model.dynamics import inverse_dynamics
    from stewart_model.kinematics import inverse_kinematics
    t = np.arange(300) * 1e-3
    pose, twist, accel = roll_demand(t)
    force = inverse_dynamics(platform, pose, twist, accel, 'enhanced').axial_force_n
    kin = inverse_kinematics(platform, pose, twist, accel)
    cur = motor_current(platform, force, kin.length_rates_m_s, kin.length_accels_m_s2).current_a
    a = PlantModel(platform, pose[0], twist[0], config=PlantConfig(substeps=substeps))
    b = PlantModel(platform, pose[0], twist[0],
                   config=PlantConfig(substeps=substeps, backend='python'))
    worst = 0.0
    for k in range(len(t)):
        a.step(cur[k])
        b.step(cur[k])
        worst = max(worst, float(np.abs(a.state_vector - b.state_vector).max()))
    oa, ob = a.outputs(), b.outputs()
    print(f'\n[plant] compiled vs interpreted over 0.3 s roll ({substeps} substeps): '
          f'max state difference {worst:.3g}')
    assert worst < 1e-12
    np.testing.assert_allclose(oa.accel, ob.accel, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(oa.screw_force_n, ob.screw_force_n, rtol=1e-12, atol=1e-8)
    np.testing.assert_allclose(oa.lengths_m, ob.lengths_m, rtol=0, atol=1e-13)


def test_lu_solve_matches_numpy_and_flags_singular():
    rng = np.random.default_rng(13)
    for _ in range(50):
        A = rng.normal(size=(6, 6))
        b = rng.normal(size=6)
        x, ok = _compiled._solve6(A, b)
        assert ok
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-9, atol=1e-11)
    A = rng.normal(size=(6, 6))
    A[3] = A[1] * 2.0
    A[:, 5] = 0.0
    assert not _compiled._solve6(A, np.ones(6))[1]


def test_constants_layout_is_complete(platform):
    legs, consts = _compiled.pack_constants(platform, PlantConfig())
    assert legs.shape == (6, len(_compiled.LEG_COLUMN_NAMES))
    assert consts.shape == (len(_compiled.CONSTANT_NAMES),)
    assert np.all(np.isfinite(consts)) and np.all(np.isfinite(legs))
    ff = _compiled.pack_feedforward_constants(platform)
    assert ff.shape == (len(_compiled.FEEDFORWARD_CONSTANT_NAMES),)


def test_unknown_backend_rejected():
    with pytest.raises(ParameterError, match='backend'):
        PlantConfig(backend='fortran')
