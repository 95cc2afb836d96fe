"""Forward kinematics (Newton-Raphson) against inverse kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings

from support.strategies import in_workspace, pose_strategy
from stewart_model import (FK_INVALID_INPUT, FK_NOT_CONVERGED, FK_OK, FK_OUTSIDE_STROKE,
                           FK_SINGULAR, SINGULAR_CONDITION_THRESHOLD, ConvergenceError,
                           InvalidInputError, SingularConfigurationError, StrokeLimitError,
                           forward_kinematics, jacobian_condition_number, leg_lengths)


@settings(max_examples=120, deadline=None)
@given(pose=pose_strategy)
def test_fk_inverts_ik_from_neutral(platform, pose):
    assume(in_workspace(platform, pose))
    res = forward_kinematics(platform, leg_lengths(platform, pose))
    assert bool(res.converged)
    assert res.residual_m <= 1e-12
    np.testing.assert_allclose(res.pose, pose, atol=1e-9)
    assert 1.0 < res.jacobian_condition < 100.0


@settings(max_examples=60, deadline=None)
@given(pose=pose_strategy)
def test_fk_warm_start(platform, pose):
    assume(in_workspace(platform, pose))
    nearby = pose + np.array([1e-3, -1e-3, 2e-3, 1e-3, 1e-3, -2e-3])
    res = forward_kinematics(platform, leg_lengths(platform, pose), initial_pose=nearby)
    np.testing.assert_allclose(res.pose, pose, atol=1e-9)
    assert res.iterations <= 4


def test_fk_exact_start_needs_no_iteration(platform):
    pose = np.array([0.02, 0.01, 0.1, 0.05, -0.03, 0.08])
    res = forward_kinematics(platform, leg_lengths(platform, pose), initial_pose=pose)
    assert res.iterations <= 1
    np.testing.assert_allclose(res.pose, pose, atol=1e-12)


def test_fk_batch(platform):
    rng = np.random.default_rng(11)
    poses = rng.uniform([-0.1, -0.1, -0.1, -0.15, -0.15, -0.2],
                        [0.1, 0.1, 0.2, 0.15, 0.15, 0.2], (300, 6))
    lengths = leg_lengths(platform, poses)
    ok = ((lengths > platform.min_length_m) & (lengths < platform.max_length_m)).all(axis=1)
    res = forward_kinematics(platform, lengths[ok])
    assert res.converged.all(), res.message
    np.testing.assert_allclose(res.pose, poses[ok], atol=1e-9)
    assert res.pose.shape == (ok.sum(), 6)
    assert 'converged for all' in res.message


def test_fk_paper_demands(platform):
    """The two paper demands at their extremes: +300 mm heave, +-13 deg roll."""
    for pose in ([0, 0, 0.3, 0, 0, 0], [0, 0, 0, np.radians(13), 0, 0],
                 [0, 0, 0, -np.radians(13), 0, 0]):
        res = forward_kinematics(platform, leg_lengths(platform, pose))
        np.testing.assert_allclose(res.pose, pose, atol=1e-10)


def test_fk_outside_stroke(platform):
    lengths = np.full(6, platform.max_length_m + 0.01)
    with pytest.raises(StrokeLimitError, match='outside the stroke'):
        forward_kinematics(platform, lengths)
    res = forward_kinematics(platform, lengths, raise_on_failure=False)
    assert res.status == FK_OUTSIDE_STROKE and not res.converged


def test_fk_nan(platform):
    lengths = platform.neutral_lengths_m.copy()
    lengths[3] = np.nan
    with pytest.raises(InvalidInputError, match='non-finite input'):
        forward_kinematics(platform, lengths)
    both = np.stack([platform.neutral_lengths_m, lengths])
    res = forward_kinematics(platform, both, raise_on_failure=False)
    assert res.status.tolist() == [FK_OK, FK_INVALID_INPUT]
    assert res.converged.tolist() == [True, False]
    assert 'sample 1' in res.message


def test_fk_non_assemblable(platform):
    """Legs 0 and 1 differ by more than |B0 B1| + |T0 T1|: no pose realises them."""
    lengths = platform.neutral_lengths_m.copy()
    lengths[0], lengths[1] = 0.3, 2.5
    gap = (np.linalg.norm(platform.base_joints_world[0] - platform.base_joints_world[1])
           + np.linalg.norm(platform.top_joints_platform[0] - platform.top_joints_platform[1]))
    assert lengths[1] - lengths[0] > gap
    with pytest.raises(ConvergenceError, match='did not converge'):
        forward_kinematics(platform, lengths, check_stroke=False)
    res = forward_kinematics(platform, lengths, raise_on_failure=False, check_stroke=False)
    assert not res.converged and res.status == FK_NOT_CONVERGED
    assert res.residual_m > 1e-3


def test_fk_singular(platform):
    """Yaw of 90 deg is the classic singularity of this 3-fold layout."""
    pose = np.array([0, 0, 0, 0, 0, np.pi / 2])
    assert jacobian_condition_number(platform, pose) > SINGULAR_CONDITION_THRESHOLD
    lengths = leg_lengths(platform, pose)
    with pytest.raises(SingularConfigurationError, match='singular configuration'):
        forward_kinematics(platform, lengths, initial_pose=pose, check_stroke=False)
    res = forward_kinematics(platform, lengths, initial_pose=pose, check_stroke=False,
                             raise_on_failure=False)
    assert res.status == FK_SINGULAR


def test_fk_iteration_cap(platform):
    pose = np.array([0.05, 0.03, 0.15, 0.08, -0.06, 0.1])
    with pytest.raises(ConvergenceError, match='did not converge'):
        forward_kinematics(platform, leg_lengths(platform, pose), max_iterations=1)
    res = forward_kinematics(platform, leg_lengths(platform, pose), max_iterations=1,
                             raise_on_failure=False)
    assert res.status == FK_NOT_CONVERGED


def test_fk_bad_shape(platform):
    with pytest.raises(InvalidInputError, match='lengths_m'):
        forward_kinematics(platform, np.ones(5))


def test_fk_single_sample_equals_its_batch_sample(platform):
    """A sample of a batch gets exactly the result of the same sample alone."""
    rng = np.random.default_rng(4)
    poses = rng.uniform([-0.1, -0.1, -0.1, -0.15, -0.15, -0.2],
                        [0.1, 0.1, 0.2, 0.15, 0.15, 0.2], (40, 6))
    lengths = leg_lengths(platform, poses)
    for start in (None, poses + 1e-3):
        batch = forward_kinematics(platform, lengths, initial_pose=start,
                                   raise_on_failure=False)
        for k in range(len(poses)):
            one = forward_kinematics(platform, lengths[k],
                                     initial_pose=None if start is None else start[k],
                                     raise_on_failure=False)
            assert int(one.status) == int(batch.status[k])
            assert int(one.iterations) == int(batch.iterations[k])
            assert one.pose.tobytes() == batch.pose[k].tobytes()
            for name in ('jacobian_condition', 'residual_m'):     # NaN/inf when rejected
                assert (np.float64(getattr(one, name)).tobytes()
                        == np.float64(getattr(batch, name)[k]).tobytes()), name


def test_fk_compiled_iteration_equals_interpreted(platform):
    """Check the compiled Newton iteration against the same source run by CPython.

    Bit for bit, from cold and warm starts, converged and capped.
    """
    from stewart_model import kernels as _compiled
    ref = _compiled.interpreted()
    legs = _compiled.leg_table(platform)
    rng = np.random.default_rng(5)
    poses = rng.uniform([-0.1, -0.1, -0.1, -0.15, -0.15, -0.2],
                        [0.1, 0.1, 0.2, 0.15, 0.15, 0.2], (15, 6))
    for pose in poses:
        lengths = leg_lengths(platform, pose)
        for start, cap in ((np.zeros(6), 30), (pose + 1e-3, 30), (np.zeros(6), 1)):
            a = _compiled.fk_newton(lengths, start.copy(), legs, platform.neutral_height_m,
                                    1e-12, cap, 0.1, 0.2)
            b = ref.fk_newton(lengths, start.copy(), legs, platform.neutral_height_m, 1e-12,
                              cap, 0.1, 0.2)
            for x, y in zip(a, b):
                assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
            assert _compiled.condition6(a[1]) == ref.condition6(b[1])
