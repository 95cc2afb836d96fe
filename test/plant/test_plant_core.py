"""PlantCore: sensors, command validation, safe action, determinism (no ROS)."""
from __future__ import annotations

import numpy as np
import pytest

from stewart_model import default_platform
from stewart_model.actuator import motor_current
from stewart_model.dynamics import inverse_dynamics
from stewart_model.errors import StrokeLimitError
from stewart_sim.plant.core import PlantCore, SafetyConfig, SensorConfig


@pytest.fixture(scope='module')
def platform():
    return default_platform()


def _static_currents(platform, pose=np.zeros(6)) -> np.ndarray:
    f = inverse_dynamics(platform, pose, np.zeros(6), np.zeros(6), 'exact').axial_force_n
    return motor_current(platform.params.actuator, f, 0.0).current_a


def test_encoder_quantises_length_to_lead_over_counts(platform) -> None:
    core = PlantCore(platform, sensor=SensorConfig(encoder_counts_per_rev=1000))
    quantum = platform.params.actuator.screw_lead_m / 1000
    m = core.measurement
    np.testing.assert_allclose(m.length_m / quantum, np.round(m.length_m / quantum), atol=1e-6)
    np.testing.assert_allclose(m.length_m, core.outputs.lengths_m, atol=quantum / 2 + 1e-15)


def test_ideal_sensor_reports_true_state(platform) -> None:
    core = PlantCore(platform, sensor=SensorConfig(encoder_counts_per_rev=0))
    core.step(np.full(6, 5.0))
    np.testing.assert_array_equal(core.measurement.length_m, core.outputs.lengths_m)
    np.testing.assert_array_equal(core.measurement.velocity_m_s, core.outputs.length_rates_m_s)


def _offset_platform(offsets):
    import dataclasses

    from stewart_model import build_platform, default_params
    from stewart_model.params import SensorParams
    return build_platform(dataclasses.replace(default_params(),
                                              sensors=SensorParams(tuple(offsets))))


def test_encoder_offsets_are_added_before_quantisation() -> None:
    """An encoder zeroed at the wrong place: reading = quantise(true length + offset)."""
    offsets = (0.0012345, -0.002, 0.0, 0.0031, -0.0004, 0.0007)
    plat = _offset_platform(offsets)
    np.testing.assert_array_equal(plat.encoder_offsets_m, offsets)
    counts = 1000
    quantum = plat.params.actuator.screw_lead_m / counts
    core = PlantCore(plat, sensor=SensorConfig(encoder_counts_per_rev=counts))
    for _ in range(3):
        true = core.outputs.lengths_m
        np.testing.assert_array_equal(core.measurement.length_m,
                                      np.round((true + np.array(offsets)) / quantum) * quantum)
        core.step(_static_currents(plat) + 2.0)
    # the velocity is a count difference: the offset cancels (same counts as without it)
    plain = PlantCore(default_platform(), sensor=SensorConfig(encoder_counts_per_rev=0))
    ideal = PlantCore(plat, sensor=SensorConfig(encoder_counts_per_rev=0))
    for core_ in (plain, ideal):
        core_.step(np.full(6, 5.0))
    np.testing.assert_array_equal(ideal.measurement.length_m,
                                  plain.measurement.length_m + np.array(offsets))
    np.testing.assert_array_equal(ideal.measurement.velocity_m_s, plain.measurement.velocity_m_s)
    np.testing.assert_array_equal(ideal.outputs.lengths_m, plain.outputs.lengths_m)


@pytest.mark.parametrize(('command', 'reason'), [
    ([1.0] * 5, 'expected 6 currents'),
    ([1.0, np.nan, 1.0, 1.0, np.inf, 1.0], r'non-finite current on leg\(s\) \[2, 5\]'),
    ([1.0, 1.0, 1.0, 1.0, 1.0, -500.0], 'leg 6 beyond'),
])
def test_bad_commands_are_rejected_with_a_reason(platform, command, reason) -> None:
    core = PlantCore(platform, safety=SafetyConfig(max_command_current_a=30.0))
    before = core.outputs.pose.copy()
    import re
    assert re.search(reason, core.check_command(command) or '')
    with pytest.raises(ValueError):
        core.step(command)
    np.testing.assert_array_equal(core.outputs.pose, before)  # nothing integrated
    assert core.step_index == 0


def test_static_currents_hold_and_hold_action_holds(platform) -> None:
    core = PlantCore(platform, sensor=SensorConfig(encoder_counts_per_rev=0))
    i0 = _static_currents(platform)
    for _ in range(200):
        core.step(i0)
    assert np.max(np.abs(core.outputs.pose)) < 1e-6
    # Safe action 'hold' from a disturbed state brings the legs back to the held lengths.
    core.step(i0 + 3.0)
    held = core.outputs.lengths_m.copy()
    for _ in range(2000):
        core.step(core.safe_currents())
    assert np.max(np.abs(core.outputs.lengths_m - held)) < 2e-3
    assert np.max(np.abs(core.outputs.length_rates_m_s)) < 1e-2


def test_zero_action_lets_the_platform_sink(platform) -> None:
    core = PlantCore(platform, safety=SafetyConfig(safe_action='zero'))
    z0 = core.outputs.pose[2]
    for _ in range(100):
        core.step(core.safe_currents())
    assert core.outputs.pose[2] < z0 - 1e-4


def test_runs_are_bit_identical_with_the_same_seed(platform) -> None:
    def run() -> np.ndarray:
        core = PlantCore(platform, sensor=SensorConfig(length_noise_m=1e-5, seed=3))
        i0 = _static_currents(platform)
        out = []
        for k in range(30):
            core.step(i0 + 0.5 * np.sin(0.1 * k))
            out.append(core.measurement.length_m)
        return np.array(out)
    assert np.array_equal(run(), run())


def test_reset_outside_the_workspace_is_refused(platform) -> None:
    core = PlantCore(platform)
    with pytest.raises(StrokeLimitError):
        core.reset([0.0, 0.0, 0.9, 0.0, 0.0, 0.0])


def test_unknown_safe_action_is_a_clear_error(platform) -> None:
    with pytest.raises(ValueError, match="safe_action 'brake' is not one of hold, zero"):
        PlantCore(platform, safety=SafetyConfig(safe_action='brake'))


def test_display_endpoints_are_the_inverse_kinematics_joints() -> None:
    """The markers' joints (written out for the stepping thread) are the model's eq 20."""
    from stewart_model.kinematics import inverse_kinematics

    platform = default_platform()
    core = PlantCore(platform, sensor=SensorConfig(encoder_counts_per_rev=0))
    rng = np.random.default_rng(7)
    for _ in range(20):
        pose = np.concatenate([rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.15, 0.15, 3)])
        core.reset(pose)
        base, top = core.leg_endpoints()
        kin = inverse_kinematics(platform, pose)
        np.testing.assert_allclose(top, kin.top_joints_world, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(base, platform.base_joints_world)
