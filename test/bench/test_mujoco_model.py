"""Smoke test of bench/mujoco_model.py: the MuJoCo mechanism is the plant's mechanism.

MuJoCo is a benchmark-only extra (bench/requirements-bench.txt): without it this module
skips. Physical checks only, no timing: the exact model's gravity-holding forces hold the
MuJoCo mechanism still (at the neutral pose and at a tilted, shifted one, both loop
closures), and a short open-loop run follows our plant.
"""
from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip('mujoco')

import mujoco_model as mm  # noqa: E402
from bench_mujoco import current_history, frictionless  # noqa: E402

from stewart_model import default_platform  # noqa: E402
from stewart_model.plant_dynamics import PlantModel  # noqa: E402

POSES = {'neutral': np.zeros(6),
         'tilted': np.array([0.02, -0.03, 0.08, 0.05, -0.04, 0.06])}


@pytest.fixture(scope='module')
def platform():
    return frictionless(default_platform())


@pytest.mark.parametrize('variant', mm.VARIANTS)
@pytest.mark.parametrize('pose_name', list(POSES))
def test_static_equilibrium(platform, variant, pose_name):
    """With the exact model's holding forces the MuJoCo platform stays put for 0.1 s."""
    pose = POSES[pose_name]
    sim = mm.MujocoStewart.build(platform, variant=variant)
    sim.reset(pose)
    assert sim.constraint_violation_m() < 1e-12          # legs placed exactly by reset
    np.testing.assert_allclose(sim.pose(), pose, atol=1e-12)
    currents = mm.static_forces_n(platform, pose) / mm.force_per_amp_n(platform)
    drift = viol = 0.0
    for _ in range(100):
        sim.step(currents)
        drift = max(drift, np.abs(sim.pose() - pose).max())
        viol = max(viol, sim.constraint_violation_m())
    print(f'\n[mujoco] {variant} {pose_name}: drift {drift:.3g}, constraint {viol:.3g} m')
    assert drift < 1e-6                                   # soft constraints sag ~2e-8 m
    assert viol < 1e-6
    assert np.abs(sim.twist()).max() < 1e-5


def test_open_loop_follows_the_plant(platform):
    """0.2 s of the benchmark's current history: MuJoCo RK4 and our plant agree."""
    cur = current_history(platform, 200)
    sim = mm.MujocoStewart.build(platform)
    sim.reset()
    plant = PlantModel(platform)
    err = 0.0
    for c in cur:
        sim.step(c)
        plant.step(c)
        err = max(err, np.abs(sim.pose() - plant.state.pose).max())
    moved = np.abs(plant.state.pose).max()
    print(f'\n[mujoco] open loop 0.2 s: max pose difference {err:.3g} (motion {moved:.3g})')
    assert moved > 1e-3
    assert err < 1e-6
