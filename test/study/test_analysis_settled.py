"""The analysis separates the static offset and the start transient from the coupled motion.

On the synthetic bag of ``study_synth.py`` (closed-form signals): the static offset at the
settled pose is the one put in, the coupled surge is exactly the ratio put in, and the measure
from the first sample (kept as ``*_from_first_sample``) is the one the transient spoils.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from support.study_synth import (AMP_M, DT_NS, HOLD, OFFSET, PEAK_TRANSIENT_M, PITCH_PER_M,
                                 SURGE_RATIO, write_settled_bag)
from stewart_sim.analysis import load as L
from stewart_sim.analysis import metrics as A
from stewart_sim.analysis import results


@pytest.fixture(scope='module')
def metrics(tmp_path_factory: pytest.TempPathFactory) -> dict:
    bag = write_settled_bag(tmp_path_factory.mktemp('settled') / 'bag')
    return A.compute_metrics(L.load_run(bag))


def test_settled_pose_is_the_end_of_the_hold(metrics: dict) -> None:
    assert metrics['settled_reference'] is True
    # the raised cosine is still 0 at sample HOLD: the demand first moves at HOLD + 1
    assert metrics['settled_time_s'] == pytest.approx(HOLD * DT_NS * 1e-9, abs=1e-12)
    assert metrics['motion_start_s'] == pytest.approx((HOLD + 1) * DT_NS * 1e-9, abs=1e-12)


def test_static_offset_is_reported_apart(metrics: dict) -> None:
    off = metrics['static_offset']
    for j, dof in enumerate(L.DOF_NAMES):
        assert off[dof]['value'] == pytest.approx(OFFSET[j], abs=1e-12), dof
    assert off['x']['value_mm'] == pytest.approx(1e3 * OFFSET[0], abs=1e-9)
    assert off['pitch']['value_deg'] == pytest.approx(math.degrees(OFFSET[4]), abs=1e-9)


def test_coupled_motion_is_measured_from_the_settled_pose(metrics: dict) -> None:
    amp = metrics['amplitudes']['z']['value']
    assert amp == pytest.approx(AMP_M, rel=1e-5)      # the sampled raised cosine's peak
    x = metrics['coupling']['x']
    np.testing.assert_allclose(x['percent'], 100.0 * SURGE_RATIO, rtol=1e-9)
    np.testing.assert_allclose(x['peak_excursion'], SURGE_RATIO * amp, rtol=1e-9)
    # a constant offset is no coupled motion
    assert metrics['coupling']['y']['peak_excursion'] == pytest.approx(0.0, abs=1e-15)
    assert metrics['coupling']['roll']['peak_excursion'] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(metrics['coupling']['pitch']['per_main'],
                               math.degrees(PITCH_PER_M * amp) / (amp * 1e3), rtol=1e-9)


def test_measure_from_the_first_sample_sees_the_transient(metrics: dict) -> None:
    x = metrics['coupling']['x']
    assert x['peak_from_first_sample'] >= PEAK_TRANSIENT_M
    assert x['percent_from_first_sample'] > 20 * x['percent']
    y = metrics['coupling']['y']
    np.testing.assert_allclose(y['peak_from_first_sample'], abs(OFFSET[1]), rtol=1e-12)


def test_rows_table_and_summary_carry_the_offset(metrics: dict) -> None:
    rows = A.metrics_rows(metrics)
    assert ('static_offset', 'x', 'value', metrics['static_offset']['x']['value'], 'm') in rows
    assert any(r[:3] == ('coupling', 'x', 'percent_from_first_sample') for r in rows)
    assert 'static offset at the settled pose' in A.format_table(metrics)
    row = results.summarise(metrics, {'scenario': 's'})
    assert row['coupled_translation_dof'] == 'x'
    np.testing.assert_allclose(row['coupled_translation_percent'], 100 * SURGE_RATIO, rtol=1e-9)
    np.testing.assert_allclose(row['static_offset_translation_mm'], 20.0, rtol=1e-12)
    np.testing.assert_allclose(row['static_offset_rotation_deg'], 0.5, rtol=1e-9)


def test_no_hold_uses_the_first_sample() -> None:
    dem = np.zeros((5, 6))
    dem[1:, 2] = [0.1, 0.2, 0.3, 0.2]
    assert A._settled_index(dem) == (0, True)
    assert A._settled_index(np.zeros((5, 6))) == (0, False)
    dem[:, 2] = [0.0, 0.0, 0.0, 1e-13, 0.5]              # below the 1e-12 tolerance: held
    assert A._settled_index(dem) == (3, True)
