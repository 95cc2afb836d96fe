"""One sample or a batch at stewart_model's public boundary (issue #22, item 6).

The numpy kernels take batches only; ``kinematics.as_batch`` lifts one sample to a batch of
one and ``kinematics.unbatch`` gives the caller's shape back. So a sample's result is the
batch-of-one result bit for bit, and, where the samples do not share a stopping rule, the
same sample's row of a larger batch; shapes come back as they went in; bad input is refused
naming what was wrong.
"""

from __future__ import annotations

import numpy as np
import pytest

from stewart_model import (MODELS, InvalidInputError, LegKinematics, default_params,
                           inverse_dynamics, inverse_kinematics, jacobian_condition_number,
                           leg_jacobian, leg_lengths, platform_wrench)
from stewart_model.geometry import build_platform
from stewart_model.kinematics import as_batch, unbatch
from stewart_model.plant_dynamics import plant_acceleration


@pytest.fixture(scope='module')
def platform():
    return build_platform(default_params())


def _demands(n: int, seed: int = 11):
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-1, 1, (n, 6)) * [0.05, 0.05, 0.05, 0.1, 0.1, 0.1]
    return pose, rng.uniform(-1, 1, (n, 6)) * 0.3, rng.uniform(-1, 1, (n, 6)) * 3.0


def _results(platform, pose, twist, accel):
    """Every public numpy result of one input, by name."""
    out = {}
    kin = inverse_kinematics(platform, pose, twist, accel)
    for name in LegKinematics.FIELDS:
        out['kin.' + name] = getattr(kin, name)
    out['leg_lengths'] = leg_lengths(platform, pose)
    out['leg_jacobian'] = leg_jacobian(platform, pose)
    out['condition'] = jacobian_condition_number(platform, pose)
    out['wrench'] = platform_wrench(platform, pose, twist, accel)
    for model in MODELS:
        f = inverse_dynamics(platform, pose, twist, accel, model)
        for part in ('axial_force_n', 'platform_n', 'legs_n', 'friction_n',
                     'top_joint_axial_force_n', 'top_joint_force_on_platform_n'):
            if getattr(f, part) is not None:
                out[f'{model}.{part}'] = getattr(f, part)
    acc = plant_acceleration(platform, pose, twist, accel)
    for key in ('accel', 'screw_force_n', 'lengths_m', 'current_saturated'):
        out['plant.' + key] = acc[key]
    return out


def test_one_sample_is_its_batch_of_one_bit_for_bit(platform):
    pose, twist, accel = _demands(4)
    for k in range(4):
        one = _results(platform, pose[k], twist[k], accel[k])
        batch1 = _results(platform, pose[k:k + 1], twist[k:k + 1], accel[k:k + 1])
        for name, value in one.items():
            assert value.shape == batch1[name].shape[1:], name
            assert np.array_equal(value, batch1[name][0]), name


def test_one_sample_is_its_row_of_a_batch_bit_for_bit(platform):
    """All but ``exact`` and the plant (their friction loops stop on the whole batch)."""
    pose, twist, accel = _demands(7)
    batch = _results(platform, pose, twist, accel)
    coupled = ('exact.', 'plant.')
    for k in range(7):
        one = _results(platform, pose[k], twist[k], accel[k])
        for name, value in one.items():
            if not name.startswith(coupled):
                assert np.array_equal(value, batch[name][k]), name


def test_single_sample_shapes_and_lead_shapes_come_back(platform):
    pose, twist, accel = _demands(6)
    one = _results(platform, pose[0], twist[0], accel[0])
    assert one['kin.lengths_m'].shape == (6,)
    assert one['kin.rotation'].shape == (3, 3)
    assert one['kin.leg_frames'].shape == (6, 3, 3)
    assert one['leg_jacobian'].shape == (6, 6)
    assert one['condition'].shape == ()
    assert one['exact.top_joint_force_on_platform_n'].shape == (6, 3)
    shaped = _results(platform, pose.reshape(2, 3, 6), twist.reshape(2, 3, 6),
                      accel.reshape(2, 3, 6))
    flat = _results(platform, pose, twist, accel)
    for name, value in flat.items():
        assert shaped[name].shape == (2, 3) + value.shape[1:], name
        if not name.startswith(('exact.', 'plant.')):
            assert np.array_equal(shaped[name].reshape(value.shape), value), name


def test_as_batch_lifts_and_unbatch_restores():
    x = np.arange(6.0)
    a, lead = as_batch(x, 'pose')
    assert a.shape == (1, 6) and lead == ()
    assert unbatch(a, lead).shape == (6,)
    b, lead = as_batch(np.zeros((2, 3, 6)), 'pose')
    assert b.shape == (6, 6) and lead == (2, 3)
    assert unbatch(np.zeros((6, 4, 5)), lead).shape == (2, 3, 4, 5)
    x[0] = 9.0                                   # an own copy: later changes do not leak
    assert a[0, 0] == 0.0


@pytest.mark.parametrize('value, match', [
    (1.0, r'pose: expected shape \(\.\.\., 6\), got \(\)'),
    (np.zeros(5), r'pose: expected shape \(\.\.\., 6\), got \(5,\)'),
    (np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]), 'pose: non-finite value nan at sample 0, '
                                                  'component 2'),
    (np.array([[0.0] * 6, [0.0, 0.0, 0.0, 0.0, np.inf, 0.0]]),
     'pose: non-finite value inf at sample 1, component 4'),
])
def test_bad_input_is_refused_naming_what_was_wrong(platform, value, match):
    with pytest.raises(InvalidInputError, match=match):
        leg_lengths(platform, value)
    with pytest.raises(InvalidInputError, match=match):
        inverse_kinematics(platform, value)


def test_sample_counts_must_match_the_poses(platform):
    pose, twist, accel = _demands(3)
    with pytest.raises(InvalidInputError, match='twist: expected 3 samples like pose, got 2'):
        inverse_dynamics(platform, pose, twist[:2], accel)
    with pytest.raises(InvalidInputError, match='accel: expected 1 samples like pose, got 3'):
        inverse_dynamics(platform, pose[0], twist[0], accel, 'exact')


def _wide_poses(n: int, seed: int = 5):
    """Poses across and beyond the workspace (the kernels need no stroke): ±0.3 m, ±0.6 rad."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (n, 6)) * [0.3, 0.3, 0.3, 0.6, 0.6, 0.6]


def test_the_public_face_sends_one_sample_compiled_and_a_batch_through_numpy(platform,
                                                                            monkeypatch):
    """``stewart_model.leg_lengths`` / ``leg_jacobian``: a sample never reaches numpy."""
    import stewart_model
    from stewart_model import dispatch, kinematics
    assert stewart_model.leg_lengths is dispatch.leg_lengths
    assert stewart_model.leg_jacobian is dispatch.leg_jacobian
    calls = []
    for name in ('leg_lengths', 'leg_jacobian'):
        real = getattr(kinematics, name)
        monkeypatch.setattr(kinematics, name,
                            lambda *a, _real=real, _name=name: calls.append(_name) or _real(*a))
    pose = _wide_poses(3)
    dispatch.leg_lengths(platform, pose[0])
    dispatch.leg_jacobian(platform, pose[0])
    assert calls == []
    dispatch.leg_lengths(platform, pose)
    dispatch.leg_jacobian(platform, pose[:1])
    assert calls == ['leg_lengths', 'leg_jacobian']


def test_compiled_sample_is_the_numpy_row_bit_for_bit(platform):
    """The compiled kernel and the numpy batch run the same per-leg equations: same bits."""
    from stewart_model import kinematics
    pose = _wide_poses(2000)
    lengths = kinematics.leg_lengths(platform, pose)
    J = kinematics.leg_jacobian(platform, pose)
    for k in range(pose.shape[0]):
        assert np.array_equal(leg_lengths(platform, pose[k]), lengths[k]), k
        assert np.array_equal(leg_jacobian(platform, pose[k]), J[k]), k


def test_compiled_sample_refuses_what_numpy_refuses(platform):
    """Out of range or non-finite samples get the numpy path's messages, not a compiled NaN."""
    far = np.array([2e6, 0.0, 0.0, 0.0, 0.0, 0.0])
    for fn in (leg_lengths, leg_jacobian):
        with pytest.raises(InvalidInputError, match='position component 0 of sample 0'):
            fn(platform, far)
        with pytest.raises(InvalidInputError, match='non-finite value inf at sample 0'):
            fn(platform, [0.0, np.inf, 0.0, 0.0, 0.0, 0.0])
    big = np.full(6, 1e308)                  # finite, but its sum overflows: numpy decides
    with pytest.raises(InvalidInputError, match='beyond'):
        leg_lengths(platform, big)
