"""The compiled controller step: held to its interpreted self, the fast path, the guards."""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from support import closed_loop_scenario
from stewart_control import _compiled_step as cs
from stewart_control.controller import Controller, ControllerConfig, Demand, LegMeasurement
from stewart_model import kernels
from stewart_model.errors import InvalidInputError
from stewart_model.kinematics import inverse_kinematics, leg_jacobian

TEST_ROOT = Path(__file__).resolve().parents[1]   # where the support package is


def _ctrl(platform, params, **kw):
    return Controller(platform, ControllerConfig.from_params(params, **kw))


@pytest.fixture(scope='module')
def compiled_run(platform, params):
    return closed_loop_scenario.run(platform, params, Controller, ControllerConfig, Demand,
                                    LegMeasurement)


def test_scenario_visits_every_path(compiled_run):
    """The run below is only a check if it reaches the rare paths."""
    events = ' '.join(compiled_run['events'])
    for text in ('unreachable demand', 'non-finite or malformed demand', 'singularity',
                 'valid demands again', 'feedback stopped, feedforward only',
                 'feedback stopped, zero current', 'malformed leg measurement',
                 'forward kinematics did not converge', 'time went back'):
        assert text in events
    scalars = compiled_run['scalars']
    assert scalars[:, 7].max() > 10                                      # saturated steps
    assert compiled_run['compensated_dofs'].any(axis=1).mean() > 0.3
    assert np.any(compiled_run['length_correction_m'] != 0.0)


def test_compiled_step_equals_interpreted(compiled_run, tmp_path):
    """The same functions in CPython (NUMBA_DISABLE_JIT=1) give the same closed loop."""
    out = tmp_path / 'interpreted.npz'
    env = dict(os.environ, NUMBA_DISABLE_JIT='1')
    subprocess.run([sys.executable, '-m', 'support.closed_loop_scenario', str(out)],
                   check=True, env=env, cwd=TEST_ROOT, timeout=600)
    interp = np.load(out)
    assert list(interp['events']) == list(compiled_run['events'])
    for name in ('saturated', 'compensated_dofs'):
        np.testing.assert_array_equal(interp[name], compiled_run[name])
    # demand_valid, legs_fresh, converged, iterations, est. valid, counters: exactly
    np.testing.assert_array_equal(interp['scalars'][:, [0, 1, 2, 3, 6, 7, 8]],
                                  compiled_run['scalars'][:, [0, 1, 2, 3, 6, 7, 8]])
    for name in interp.files:
        if name in ('events', 'saturated', 'compensated_dofs'):
            continue
        a, b = compiled_run[name], interp[name]
        if name == 'scalars':
            # The forward kinematics' residual [m] is at the rounding floor of lengths of ~1 m
            # once converged (0, 1 or 2 ulps: 2.2e-16 vs 4.4e-16 from step 286 on an AMD
            # EPYC), so to a few ulps of 1 m; the condition number kappa to rounding amplified
            # by itself (a perturbation of J of a few eps moves kappa by ~kappa eps relative:
            # 4.3e-12 at kappa = 5.5e4 there).
            eps = 2.0 ** -52
            np.testing.assert_allclose(a[:, 4], b[:, 4], rtol=1e-12, atol=8 * eps,
                                       equal_nan=True)
            ka, kb = a[:, 5], b[:, 5]
            np.testing.assert_array_equal(np.isnan(ka), np.isnan(kb))
            both = ~np.isnan(kb)
            assert np.all(np.abs(ka[both] - kb[both])
                          <= (1e-12 + 64 * eps * kb[both]) * kb[both])
            assert a.shape[1] == 9
            continue
        # To rounding (numpy's and libm's elementary functions), relative to the largest value
        # of the series. (Relative to each step's vector held on the Intel Xeon the suite was
        # written on, not on an AMD EPYC: from step 286 the corrections and the feedback, which
        # are differences of lengths of ~1 m times gains, differ by 2.7e-15 m and 6.1e-12 A,
        # about 12 ulps of the lengths, i.e. 2e-11 of the small vectors of those steps.)
        scale = np.max(np.abs(b))
        assert np.all(np.abs(a - b) <= 1e-12 * scale), name


def test_step_arrays_equals_step(platform, params):
    a = _ctrl(platform, params, coupling_compensation=True)
    b = _ctrl(platform, params, coupling_compensation=True)
    for k in range(40):
        pose = np.array([0.0, 0.0, 0.01 * k, 0.002 * k, 0.0, 0.0])
        kin = inverse_kinematics(platform, 0.99 * pose)
        cmd = a.step(k * 1e-3, Demand(pose), LegMeasurement(kin.lengths_m, kin.length_rates_m_s,
                                                            np.zeros(6)))
        out = b.step_arrays(k * 1e-3, pose, None, None, np.array(kin.lengths_m),
                            np.array(kin.length_rates_m_s), monitor=(k % 10 == 0))
        for name in ('total_a', 'feedforward_a', 'feedback_a', 'saturated', 'demanded_length_m',
                     'demanded_velocity_m_s', 'demanded_force_n', 'length_correction_m',
                     'pose_correction', 'compensated_dofs', 'pid_integral_a'):
            np.testing.assert_array_equal(getattr(out, name), getattr(cmd, name), err_msg=name)
        np.testing.assert_array_equal(out.estimate_pose, cmd.pose_estimate.pose)
        np.testing.assert_array_equal(out.demand_pose, cmd.demand.pose)
        assert (out.demand_valid, out.legs_fresh, out.estimate_converged,
                out.estimate_iterations, out.estimate_residual_m, out.estimate_valid) == (
            cmd.demand_valid, cmd.legs_fresh, cmd.pose_estimate.converged,
            cmd.pose_estimate.iterations, cmd.pose_estimate.residual_m, cmd.pose_estimate.valid)
        # The condition number only when asked (monitor), and then the same.
        if k % 10 == 0:
            assert out.estimate_jacobian_condition == cmd.pose_estimate.jacobian_condition
        else:
            assert math.isnan(out.estimate_jacobian_condition)
    assert out.events == () and out.saturation_events == cmd.saturation_events


def test_step_output_is_reused_and_read_only(platform, params):
    ctrl = _ctrl(platform, params)
    lengths = np.array(platform.neutral_lengths_m, dtype=float)
    first = ctrl.step_arrays(0.0, np.zeros(6), None, None, lengths, np.zeros(6))
    kept = first.total_a.copy()
    second = ctrl.step_arrays(1e-3, np.zeros(6), None, None, lengths - 0.001, np.zeros(6))
    assert second is first and second.total_a is first.total_a   # no new objects per step
    assert not np.array_equal(second.total_a, kept)               # overwritten in place
    with pytest.raises(ValueError):
        second.total_a[0] = 1.0
    with pytest.raises(TypeError):                                # no silent compilation
        ctrl.step_arrays(2e-3, np.zeros(6, dtype=np.float32), None, None, lengths, np.zeros(6))


def test_rejected_demand_on_the_fast_path_names_the_arrays(platform, params):
    ctrl = _ctrl(platform, params)
    lengths = np.array(platform.neutral_lengths_m, dtype=float)
    out = ctrl.step_arrays(0.0, np.array([0.0, 0.0, math.inf, 0, 0, 0]), None, None, lengths,
                           np.zeros(6))
    assert not out.demand_valid and out.rejected_demands == 1
    assert 'non-finite or malformed demand (pose [0.0, 0.0, inf' in out.events[0]
    out = ctrl.step_arrays(1e-3, None, None, None, None)          # neither demand nor legs
    assert out.events == ('valid demands again',) and out.legs_fresh


@pytest.mark.parametrize('seed', range(5))
def test_frobenius_bound_is_an_upper_bound_of_the_condition(seed):
    """The bound the step's condition guard uses (the model's one), on ill-conditioned J."""
    rng = np.random.default_rng(seed)
    w1, w2 = np.empty((6, 6)), np.empty((6, 6))
    for scale in (1.0, 1e-3, 1e-6, 1e-9):
        u, _, vt = np.linalg.svd(rng.normal(size=(6, 6)))
        sigma = np.array([1.0, 0.7, 0.5, 0.3, 0.1, scale])
        a = (u * sigma) @ vt
        bound = kernels.frobenius_condition6_into(a, w1, w2)
        cond = np.linalg.cond(a)
        assert cond * (1.0 - 1e-6) <= bound <= 6.0 * cond * (1.0 + 1e-6)
    assert kernels.frobenius_condition6_into(np.zeros((6, 6)), w1, w2) == math.inf
    assert kernels.frobenius_condition6_into(np.full((6, 6), math.nan), w1, w2) == math.inf


@pytest.mark.parametrize('limit', [2.4, 2.6, 3.0, 10.0, 15.0, 100.0])
def test_condition_guard_decides_as_the_exact_condition(platform, limit):
    """Accepted by the bound, or decided by the exact value: always the exact decision."""
    rng = np.random.default_rng(3)
    w1, w2 = np.empty((6, 6)), np.empty((6, 6))
    poses = rng.uniform(-1, 1, (300, 6)) * [0.1, 0.1, 0.15, 0.3, 0.3, 0.4] + [0, 0, 0.1, 0, 0, 0]
    by_bound = 0
    for jac in leg_jacobian(platform, poses):
        ok, cond = cs._condition_ok(jac, limit, w1, w2)
        exact = kernels.condition6(jac)
        assert ok == (exact <= limit)
        if math.isnan(cond):
            by_bound += 1
        else:
            assert cond == exact
    if limit >= 100.0:
        assert by_bound == len(poses)                 # the common case costs no exact value


def test_failed_feedforward_model_is_reported_once(params):
    """The exact model's fixed point failing in the step: zero feedforward, one event each way.

    Joint friction radii of 0.15 m (60x the platform's) make the exact inverse dynamics'
    friction fixed point diverge for a fast demand and converge at rest (what
    ``stewart_model.feedforward`` says of the same demands, checked first).
    """
    from stewart_model import build_platform, feedforward, params_from_dict, params_to_dict
    from stewart_model.errors import ConvergenceError
    data = params_to_dict(params)
    data['joint_friction'].update(spherical_m=0.15, universal_m=0.15)
    rough = build_platform(params_from_dict(data))
    rest, fast = (np.zeros(6), np.zeros(6)), (np.full(6, 0.1), np.full(6, 2.0))
    ok = feedforward(rough, np.zeros(6), *rest, 'exact')
    with pytest.raises(ConvergenceError):
        feedforward(rough, np.zeros(6), *fast, 'exact')
    ctrl = _ctrl(rough, params, feedforward_model='exact')
    legs = LegMeasurement(rough.neutral_lengths_m, np.zeros(6), np.zeros(6))
    good = ctrl.step(0.0, Demand(np.zeros(6), *rest), legs)
    assert good.events == ()
    np.testing.assert_array_equal(good.feedforward_a, ok.current_a)
    bad = ctrl.step(1e-3, Demand(np.zeros(6), *fast), legs)
    assert bad.events == ("feedforward model 'exact' failed (feedforward (exact): friction "
                          "fixed point did not converge in 50 iterations at pose "
                          "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0].); feedforward zero",)
    np.testing.assert_array_equal(bad.feedforward_a, np.zeros(6))
    np.testing.assert_array_equal(bad.demanded_force_n, np.zeros(6))
    assert ctrl.step(2e-3, Demand(np.zeros(6), *fast), legs).events == ()
    back = ctrl.step(3e-3, Demand(np.zeros(6), *rest), legs)
    assert back.events == ('feedforward model working again',)
    np.testing.assert_array_equal(back.feedforward_a, ok.current_a)


def test_non_finite_step_time_raises_as_the_pid_did(platform, params):
    ctrl = _ctrl(platform, params)
    legs = LegMeasurement(platform.neutral_lengths_m, np.zeros(6), np.zeros(6))
    ctrl.step(0.0, Demand(np.zeros(6)), legs)
    ctrl.step(math.nan, Demand(np.zeros(6)), legs)           # stale: nan - nan is no age
    with pytest.raises(InvalidInputError, match='dt_s: must be finite'):
        ctrl.step(1e-3, Demand(np.zeros(6)), legs)
