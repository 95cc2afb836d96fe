"""``plant.initial_state: equilibrium``: the plant starts where the closed loop settles.

The controller's PID integrates, so at rest it holds its own inverse kinematics of the demand
(less its encoder offsets); the plant then sits at ``FK_plant(IK_ctrl(q) + o_ctrl - o_plant)``
(:func:`stewart_model.asbuilt.static_pose_error`, checked there against the exact FK). These
tests hold the plant's start to that pose and show what it buys: the start transient of an
as-built plant under the nominal controller shrinks from centimetres to a fraction of a mm.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from support.study_runs import run_short
from stewart_model import build_platform, default_params, default_params_path, load_params
from stewart_model.asbuilt import static_pose_error, worst_case_as_built, write_as_built
from stewart_sim.plant.node import PARAMETERS, plant_config, start_pose
from stewart_ros.params import resolve_parameters


@pytest.fixture(scope='module')
def worst(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_as_built(worst_case_as_built(default_params(), 5.3),
                          tmp_path_factory.mktemp('eq') / 'wc.yaml')


def _cfg(**values):  # noqa: ANN003, ANN202
    return plant_config(resolve_parameters(PARAMETERS, values, node='plant'))


def test_same_platform_starts_at_the_demand() -> None:
    cfg = _cfg(initial_state='equilibrium', initial_pose=[0.01, 0.0, 0.1, 0.0, 0.02, 0.0])
    pose = start_pose(cfg, build_platform(default_params()))
    np.testing.assert_allclose(pose, cfg.initial_pose, atol=1e-12)
    assert start_pose(_cfg(initial_pose=[0.0, 0.0, 0.1, 0, 0, 0]), None) == (0, 0, 0.1, 0, 0, 0)


def test_as_built_plant_starts_at_the_static_pose_of_the_nominal_controller(worst: Path) -> None:
    cfg = _cfg(initial_state='equilibrium', params_file=str(worst),
               equilibrium_params_file=str(default_params_path()))
    true = build_platform(load_params(worst))
    pose = np.asarray(start_pose(cfg, true))
    expected = static_pose_error(true, build_platform(default_params()), np.zeros(6))
    np.testing.assert_array_equal(pose, expected)
    assert pose[0] == pytest.approx(0.02076, abs=1e-5)        # docs/MODEL.md: 20.76 mm


def test_run_spec_passes_the_controller_platform_and_the_first_demand(worst: Path) -> None:
    from stewart_sim.engines.scenario import build_run_spec

    spec = build_run_spec('heave_300mm', engine='inprocess', plant_params=str(worst),
                          overrides=['plant.initial_state=equilibrium'])
    plant = spec.sections['plant']
    assert plant['equilibrium_params_file'] == str(default_params_path())
    assert plant['initial_pose'] == [0.0] * 6
    spec = build_run_spec('heave_300mm', engine='inprocess', plant_params=str(worst),
                          controller_params=str(worst),
                          overrides=['plant.initial_state=equilibrium'])
    assert spec.sections['plant']['equilibrium_params_file'] == str(worst.resolve())


@pytest.mark.parametrize('state, lo_mm, hi_mm', [('equilibrium', 0.0, 0.5),
                                                  ('rest', 10.0, 40.0)])
def test_start_transient(worst: Path, tmp_path: Path, state: str, lo_mm: float,
                         hi_mm: float) -> None:
    """Peak surge motion in the 0.1 s hold: < 0.5 mm from equilibrium, > 10 mm from rest."""
    from stewart_sim.analysis.load import load_run

    run_short(tmp_path / 'bag', [f'plant.initial_state={state}'], plant_params=str(worst))
    run = load_run(tmp_path / 'bag')
    hold = run.true.stamp_ns <= 100_000_000
    x = run.true.pose[hold, 0]
    moved_mm = 1e3 * np.abs(x - x[0]).max()
    assert lo_mm <= moved_mm < hi_mm
    if state == 'equilibrium':
        assert x[0] == pytest.approx(0.020758, abs=1e-6)
