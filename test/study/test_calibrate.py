"""`stewart-sim calibrate`: a perturbed plant's joints and encoder offsets back from its bag.

* fast: an as-built draw (3 mm joints, 2 mm offsets, std) runs a 20 s six-DOF excitation with
  the tracker on (0.05 mm / 0.01 deg, 100 Hz; in-process engine); the calibration from the
  bag has full rank, residuals at the noise, every parameter within 4.5 of its a-posteriori
  standard deviations of the truth (the bound docs/MODEL.md uses) and an RMS error below a
  tenth of the deviations there were to find; the written file loads back to the estimate;
* degenerate data (heave only) are reported as unidentified, named, exit status 2; a bag
  without tracker poses is refused (exit 1);
* slow, the issue's acceptance: the worst-case 5.3 mm platform, calibrated from the bag of the
  `calibration` scenario, gives < 0.05 % coupled surge under heave_300mm (2.4 % with the
  nominal controller) and a forward-kinematics estimate within the tracker's noise of the true
  pose.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from support.study_runs import FAST_EXCITATION, run_short
from stewart_model import build_platform, default_params, load_params
from stewart_model.asbuilt import ToleranceSpec, draw_as_built, worst_case_as_built, write_as_built
from stewart_model.calibration import parameter_vector
from stewart_sim.cli import main as cli

NOISE_M, NOISE_RAD = 5e-5, math.radians(0.01)
TRACKER = ('plant.tracker_rate_hz=100.0', f'plant.tracker_noise_m={NOISE_M!r}',
           f'plant.tracker_noise_rad={NOISE_RAD!r}', 'plant.initial_state=equilibrium')
EXCITATION = FAST_EXCITATION


@pytest.fixture(scope='module')
def drawn(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp('cal')
    truth = write_as_built(draw_as_built(default_params(), ToleranceSpec(
        base_joint_mm=3.0, top_joint_mm=3.0, encoder_offset_mm=2.0), 11), root / 'truth.yaml',
        seed=11)
    run_short(root / 'bag', (*EXCITATION, *TRACKER), short=(), plant_params=str(truth),
              record_rate_hz=100.0)
    return {'root': root, 'truth': truth, 'bag': root / 'bag'}


def test_perturbed_plant_is_calibrated_back(drawn: dict, capsys: pytest.CaptureFixture) -> None:
    out = drawn['root'] / 'calibrated.yaml'
    assert cli.main(['calibrate', str(drawn['bag']), '-o', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'rank 42 of 42' in text and 'recovered vs true' in text
    report = json.loads(out.with_suffix('.report.json').read_text())
    assert report['full_rank'] and report['unobservable'] == []
    assert report['samples'] == 2071                      # 20.7 s of tracker at 100 Hz
    assert report['tracker_std_m'] == pytest.approx(NOISE_M)
    # residuals at the noise: tracker position plus its angle on the ~0.7 m leg lever
    assert 0.5 * NOISE_M < report['residual_rms_m'] < 4 * NOISE_M
    truth = build_platform(load_params(drawn['truth']))
    nominal = build_platform(default_params())
    error = np.asarray(report['estimate_m']) - parameter_vector(truth)
    std = np.asarray(report['parameter_std_m'])
    assert np.all(np.abs(error) <= 4.5 * std), np.max(np.abs(error) / std)
    deviation = parameter_vector(truth) - parameter_vector(nominal)
    assert np.sqrt(np.mean(error ** 2)) < 0.1 * np.sqrt(np.mean(deviation ** 2))
    assert report['truth']['file'] == str(drawn['truth'].resolve())
    np.testing.assert_allclose(report['truth']['error_m'], error, atol=1e-15)
    # the written file is the estimate (and the nominal everything else)
    calibrated = build_platform(load_params(out))
    np.testing.assert_array_equal(parameter_vector(calibrated), report['estimate_m'])
    np.testing.assert_array_equal(calibrated.per_leg.lower_mass_kg, nominal.per_leg.lower_mass_kg)
    assert 'calibrated by stewart-sim calibrate' in out.read_text().splitlines()[1]


def test_heave_only_is_reported_unidentified(tmp_path: Path, drawn: dict,
                                             capsys: pytest.CaptureFixture) -> None:
    run_short(tmp_path / 'bag', TRACKER, plant_params=str(drawn['truth']), record_rate_hz=100.0)
    assert cli.main(['calibrate', str(tmp_path / 'bag'), '-o', str(tmp_path / 'c.yaml')]) == 2
    captured = capsys.readouterr()
    # z: unobservable to second order in the (static) rotations an as-built plant has
    assert 'UNIDENTIFIED' in captured.out and 'moved together along z' in captured.out
    assert 'excite more DOFs' in captured.err
    report = json.loads((tmp_path / 'c.report.json').read_text())
    # docs/MODEL.md: heave only, rank 18 of 42 (noise-free); the tracker's noise rotates
    # the measured poses a little, which determines nothing to 1 mm
    assert report['rank'] <= 18 and len(report['unobservable']) == 42 - report['rank']


def test_bag_without_tracker_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    run_short(tmp_path / 'bag', ('trajectory.final_hold_s=0.0',), record_rate_hz=100.0)
    assert cli.main(['calibrate', str(tmp_path / 'bag'), '-o', str(tmp_path / 'c.yaml')]) == 1
    assert 'no /tracker/pose messages' in capsys.readouterr().err
    assert not (tmp_path / 'c.yaml').exists()


def _fk_error(bag: Path) -> tuple[float, float]:
    """Return the largest |position| (m) and angle (rad) of FK estimate minus true pose.

    The controller's estimate, over the stamps both are recorded at.
    """
    from stewart_model.rotations import matrix_from_quaternion
    from stewart_sim.bags import read_messages

    def by_stamp(topic: str) -> dict:
        out = {}
        for m in read_messages(bag, [topic]):
            p, q = m.msg.pose.position, m.msg.pose.orientation
            out[m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec] = (
                np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w]))
        return out
    est, true = by_stamp('/controller/pose_estimate'), by_stamp('/platform/true_motion')
    stamps = sorted(set(est) & set(true))
    assert len(stamps) > 100
    dp = max(np.abs(est[s][0] - true[s][0]).max() for s in stamps)
    ang = 0.0
    for s in stamps:
        R = matrix_from_quaternion(est[s][1][None])[0] @ matrix_from_quaternion(
            true[s][1][None])[0].T
        ang = max(ang, math.acos(min(1.0, (np.trace(R) - 1.0) / 2.0)))
    return dp, ang


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_worst_case_platform_calibrated_from_its_bag(tmp_path: Path) -> None:
    from stewart_sim.analysis.load import load_run
    from stewart_sim.analysis.metrics import compute_metrics

    wc = write_as_built(worst_case_as_built(default_params(), 5.3), tmp_path / 'wc.yaml')
    run_short(tmp_path / 'cal', (), scenario='calibration', short=(), plant_params=str(wc),
              record_rate_hz=100.0)
    assert cli.main(['calibrate', str(tmp_path / 'cal'), '-o', str(tmp_path / 'c.yaml')]) == 0
    report = json.loads((tmp_path / 'c.report.json').read_text())
    assert report['truth']['max_joint_error_mm'] < 0.5          # of 5.3 mm
    coupled = {}
    for name, ctrl in (('nominal', None), ('calibrated', str(tmp_path / 'c.yaml'))):
        run_short(tmp_path / name, ['plant.initial_state=equilibrium'], short=(),
                  plant_params=str(wc), controller_params=ctrl)
        coupled[name] = compute_metrics(load_run(tmp_path / name))['coupling']['x']['percent']
        if name == 'calibrated':
            dp, ang = _fk_error(tmp_path / name)
            assert dp < NOISE_M and ang < NOISE_RAD     # within one tracker std
    assert coupled['calibrated'] < 0.05
    assert 2.0 < coupled['nominal'] < 3.0
