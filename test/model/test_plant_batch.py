"""N plants stepped as one batch (plant_dynamics.PlantBatch) against N single plants.

Each plant of a batch runs the compiled step of a single PlantModel with its own leg table
and constants, so the batch must follow the single plants bit for bit, whatever their
parameters: as-built draws (every per-leg value different), a frictionless platform next to
one with friction, legs driven into the end stops, several substeps.
"""

from __future__ import annotations

import numpy as np
import pytest

from support.dynamics_fixtures import as_built_spec, make_platform, roll_demand
from stewart_model import build_platform, default_params
from stewart_model.asbuilt import draw_as_built
from stewart_model.errors import InvalidInputError, ParameterError
from stewart_model.plant_dynamics import PlantBatch, PlantConfig, PlantModel

SPEC = as_built_spec()


@pytest.fixture(scope='module')
def platforms():
    nominal = default_params()
    drawn = [build_platform(draw_as_built(nominal, SPEC, seed=s)) for s in range(4)]
    flat = make_platform(**{'joint_friction.spherical_m': 0.0,
                            'joint_friction.universal_m': 0.0,
                            'actuator.screw_friction_coefficient': 0.0})
    return drawn + [flat, build_platform(nominal)]


def _currents(platform, n, scale=1.0):
    """Feedforward currents of a +-13 deg roll (not exact for an as-built plant)."""
    from stewart_model.actuator import motor_current
    from stewart_model.dynamics import inverse_dynamics
    from stewart_model.kinematics import inverse_kinematics
    t = np.arange(n) * 1e-3
    pose, twist, accel = roll_demand(t)
    force = inverse_dynamics(platform, pose, twist, accel, 'enhanced').axial_force_n
    kin = inverse_kinematics(platform, pose, twist, accel)
    return motor_current(platform, force, kin.length_rates_m_s,
                         kin.length_accels_m_s2).current_a * scale


@pytest.mark.parametrize('substeps', [1, 2])
def test_batch_equals_single_plants_bit_for_bit(platforms, substeps):
    n_steps = 150
    # Per plant its own current history; the last plant is driven 12x hard (end stops).
    scales = [1.0] * (len(platforms) - 1) + [12.0]
    cur = np.stack([_currents(p, n_steps, s) for p, s in zip(platforms, scales)], axis=1)
    cfg = PlantConfig(substeps=substeps)
    batch = PlantBatch(platforms, cfg)
    singles = [PlantModel(p, config=cfg) for p in platforms]
    stops = 0
    for k in range(n_steps):
        with_outputs = k % 3 == 0
        batch.step(cur[k], outputs=with_outputs)
        for n, m in enumerate(singles):
            m.step(cur[k, n])
        states = batch.states
        for n, m in enumerate(singles):
            assert states[n].tobytes() == m.state_vector.tobytes(), (k, n)
        if k % 10 == 0 or with_outputs:
            rows = batch.output_array()
            for n, m in enumerate(singles):
                assert rows[n].tobytes() == m.output_array().tobytes(), (k, n)
            stops += int(np.any(rows[-1, 4] != 0.0))
    assert stops > 0                      # the end stops were exercised
    out = batch.outputs()
    assert out.lengths_m.shape == (len(platforms), 6) and out.current_saturated.dtype == bool
    assert batch.time_s == pytest.approx(n_steps * 1e-3)


def test_batch_step_is_atomic_and_names_the_failing_plant(platforms):
    batch = PlantBatch(platforms[:3])
    before = batch.states
    cur = np.zeros((3, 6))
    cur[1, 2] = np.nan
    with pytest.raises(InvalidInputError, match='plant 1: non-finite current'):
        batch.step(cur)
    np.testing.assert_array_equal(batch.states, before)
    with pytest.raises(InvalidInputError, match=r'shape \(3, 6\)'):
        batch.step(np.zeros((2, 6)))


def test_batch_needs_platforms_and_the_compiled_backend(platforms):
    with pytest.raises(ParameterError, match='at least one platform'):
        PlantBatch([])
    with pytest.raises(ParameterError, match='compiled'):
        PlantBatch(platforms[:1], PlantConfig(backend='python'))
