"""``stewart-sim calibrate``: a calibrated platform file from a recorded bag.

::

    stewart-sim run calibration --plant-params asbuilt.yaml --out runs/cal
    stewart-sim calibrate runs/cal/bag -o calibrated.yaml [--nominal YAML] [--report R.json]
    stewart-sim run heave_300mm --plant-params asbuilt.yaml --controller-params calibrated.yaml

The bag must hold the encoder readings (``/legs/state``, ``LegState.length_m``: true actuated
length + the plant's encoder offset, quantised) and the simulated tracker's poses
(``/tracker/pose``, the plant parameter ``tracker_rate_hz`` > 0, as in the ``calibration``
scenario). Samples are paired by header stamp (both are stamped with the plant step they
measure); the tracker's absolute height is turned into the model's heave with the nominal
platform's ``z_p0``. :func:`stewart_model.calibration.calibrate` then identifies the 42
kinematic parameters (joint centres ``B_i``, ``T_i`` and encoder offsets ``o_i``) by
Levenberg-Marquardt from the nominal platform, and this command writes

* the calibrated platform (the nominal file with the identified joints and offsets, a header
  with the report's summary), which ``--controller-params`` takes;
* the report (JSON, default next to the output: ``<output>.report.json``): samples, rank,
  condition number, singular values, unidentified directions named in parameter terms, the
  weakest combination per leg, residual RMS/max and the noise estimate, the a-posteriori
  standard deviation of every parameter; and, when the bag's plant parameter file is still
  there with the recorded sha256 (a simulation: the truth is known), the recovered minus true
  errors of every parameter against what there was to find (true minus nominal).

Identifiable, with noisy data: measured poses are never exactly degenerate (the tracker's
noise alone rotates a heave-only record a little), so an exact rank says 42 of 42 for any data.
A direction counts as identified when the data determine it to ``--identified-std-mm``
(default 1 mm, one standard deviation): singular value ``sigma_i >= s / tol`` with ``s`` the
fit's noise estimate. Below that the report names it (the SVD's rank tolerance is set to
``s / (tol sigma_max)``, :func:`stewart_model.calibration.calibrate`'s ``rank_rtol``); with
a full design every direction passes (the calibration scenario: weakest 0.17 mm).

Exit status: 0 on success, 1 on a bad input (no tracker topic, no common stamps, ...), 2 when
the data leave some direction unidentified (the files are written anyway, the report names
the directions).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stewart_ros.names import TOPIC_LEG_STATE, TOPIC_TRACKER_POSE

__all__ = ['BagCalibrationData', 'calibration_data_from_bag', 'calibrate_bag', 'truth_of_bag',
           'add_parser', 'main']


class CalibrateError(Exception):
    """The bag cannot be calibrated from (the message says why)."""


@dataclass(frozen=True)
class BagCalibrationData:
    """Calibration samples read from a bag.

    Attributes
    ----------
    data : stewart_model.calibration.CalibrationData
        Encoder readings and tracked poses, paired by stamp.
    stamps_ns : ndarray of int (N,)
        The stamps of the pairs [ns].
    tracker_std_m, tracker_std_rad : float
        The tracker's stated noise (square roots of the covariance diagonal of its first
        message) [m, rad].
    """

    data: Any
    stamps_ns: np.ndarray
    tracker_std_m: float
    tracker_std_rad: float


def calibration_data_from_bag(bag: str | Path, neutral_height_m: float, *,
                              every: int = 1) -> BagCalibrationData:
    """Pair the encoder readings and tracker poses of ``bag`` by stamp.

    Parameters
    ----------
    bag : path
        Bag directory.
    neutral_height_m : float
        ``z_p0`` of the nominal platform: heave = tracked absolute z - ``z_p0`` [m].
    every : int
        Keep every ``every``-th pair (>= 1).

    Raises
    ------
    CalibrateError
        No tracker messages, no LegState, or no common stamps.
    """
    from stewart_model.calibration import CalibrationData
    from stewart_model.rotations import rpy_from_quaternion
    from stewart_ros import wire
    from stewart_ros.decode import stamp_ns
    from stewart_sim.bags import BagError, read_messages

    if every < 1:
        raise CalibrateError(f'--every: must be >= 1, got {every}.')
    legs: dict[int, np.ndarray] = {}
    tracked: dict[int, np.ndarray] = {}
    cov = None
    try:
        for m in read_messages(bag, [TOPIC_LEG_STATE], raw=True):
            state = wire.decode_leg_state(bytes(m.raw or b''))
            legs[int(state.stamp_ns)] = np.asarray(state.length_m, dtype=float)
        for m in read_messages(bag, [TOPIC_TRACKER_POSE]):
            msg = m.msg
            stamp = stamp_ns(msg)
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            tracked[stamp] = np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w], dtype=float)
            if cov is None:
                cov = np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6)
    except BagError as err:
        raise CalibrateError(str(err)) from None
    if not tracked:
        raise CalibrateError(f'{bag}: no {TOPIC_TRACKER_POSE} messages; record a run with '
                             'the tracker on (plant.tracker_rate_hz > 0, e.g. the calibration '
                             'scenario).')
    if not legs:
        raise CalibrateError(f'{bag}: no {TOPIC_LEG_STATE} messages.')
    stamps = np.array(sorted(set(legs) & set(tracked)), dtype=np.int64)[::every]
    if len(stamps) < 7:
        raise CalibrateError(f'{bag}: {len(stamps)} stamps with both a tracker pose and a '
                             'LegState; need at least 7 (42 parameters).')
    lengths = np.array([legs[int(s)] for s in stamps])
    t = np.array([tracked[int(s)] for s in stamps])
    poses = np.column_stack([t[:, 0], t[:, 1], t[:, 2] - neutral_height_m,
                             rpy_from_quaternion(t[:, 3:7])])
    assert cov is not None
    return BagCalibrationData(CalibrationData(lengths, poses), stamps,
                              float(math.sqrt(max(cov[0, 0], 0.0))),
                              float(math.sqrt(max(cov[3, 3], 0.0))))


def truth_of_bag(bag: str | Path) -> Path | None:
    """Return the plant's parameter file of a bag: if there with its recorded sha256."""
    from stewart_sim.bags import bag_custom_data
    from stewart_sim.engines.scenario import resolve_portable_path

    custom = bag_custom_data(bag)
    name = custom.get('stewart/plant_params')
    digest = custom.get('stewart/plant_params_sha256')
    path = resolve_portable_path(name) if name else None
    if path is None or not digest or not path.is_file():
        return None
    if hashlib.sha256(Path(path).read_bytes()).hexdigest() != digest:
        return None
    return Path(path)


def _vec(x: np.ndarray, scale: float = 1.0) -> list:
    return [float(v) * scale for v in np.asarray(x).ravel()]


#: Default of ``--identified-std-mm``: a direction determined worse than this is reported [m].
IDENTIFIED_STD_M = 1e-3


def calibrate_bag(bag: str | Path, out: str | Path, *, nominal: str | Path | None = None,
                  report_path: str | Path | None = None, every: int = 1,
                  identified_std_m: float = IDENTIFIED_STD_M) -> dict[str, Any]:
    """Calibrate from ``bag``, write the calibrated platform and the report (module docstring).

    Returns
    -------
    dict
        The report written as JSON (lengths in m; ``*_mm`` entries in mm).

    Raises
    ------
    CalibrateError
        The bag holds no usable calibration data.
    stewart_model.errors.StewartError
        Bad nominal file, or a calibrated platform that is not valid.
    """
    from stewart_model import build_platform, default_params_path, load_params, save_params
    from stewart_model.calibration import calibrate

    nominal_path = Path(nominal) if nominal else default_params_path()
    nominal_params = load_params(nominal_path)
    nominal_platform = build_platform(nominal_params)
    samples = calibration_data_from_bag(bag, nominal_platform.neutral_height_m, every=every)
    if not (math.isfinite(identified_std_m) and identified_std_m > 0.0):
        raise CalibrateError(f'--identified-std-mm: must be > 0, got {1e3 * identified_std_m}.')
    result = calibrate(samples.data, nominal_params)
    rep = result.report
    sv = np.asarray(rep.singular_values)
    floor = rep.noise_estimate_m / identified_std_m      # sigma below which std > tolerance
    if sv[-1] < floor and sv[0] > 0.0:
        # Same data, same start: the same solution, reported with the practical tolerance.
        result = calibrate(samples.data, nominal_params, rank_rtol=floor / float(sv[0]))
        rep = result.report
    out = Path(out)
    report_path = Path(report_path) if report_path else out.with_suffix('.report.json')
    header = ['Calibrated platform parameters (stewart_model format; load with load_params).',
              f'calibrated by stewart-sim calibrate from {Path(bag).resolve()}',
              f'nominal: {nominal_path}', f'report: {report_path.resolve()}',
              *rep.summary().splitlines()]
    save_params(result.params, out, header)
    report = _report(bag, nominal_path, out, samples, result, identified_std_m)
    truth_file = truth_of_bag(bag)
    if truth_file is not None:
        report['truth'] = _against_truth(truth_file, result, nominal_platform)
    report_path.write_text(json.dumps(report, indent=2) + '\n', encoding='utf-8')
    return report


def _report(bag: str | Path, nominal_path: Path, out: Path, samples: BagCalibrationData,
            result: Any, identified_std_m: float) -> dict[str, Any]:
    """Return the calibration report (without ``truth``): data, rank, residuals, estimate."""
    from stewart_model.calibration import PARAMETER_NAMES

    rep = result.report
    return {
        'bag': str(Path(bag).resolve()), 'nominal': str(nominal_path), 'output': str(out),
        'samples': rep.samples, 'first_stamp_s': float(samples.stamps_ns[0]) * 1e-9,
        'last_stamp_s': float(samples.stamps_ns[-1]) * 1e-9,
        'tracker_std_m': samples.tracker_std_m, 'tracker_std_rad': samples.tracker_std_rad,
        'rank': rep.rank, 'parameters': len(PARAMETER_NAMES), 'full_rank': rep.full_rank,
        'rank_rtol': rep.rank_rtol, 'identified_std_m': identified_std_m,
        'condition_number': _finite(rep.condition_number),
        'singular_values': _vec(rep.singular_values),
        'unobservable': rep.unobservable,
        'weakest_per_leg': [leg.weakest for leg in rep.legs],
        'residual_rms_m': rep.residual_rms_m, 'residual_max_m': rep.residual_max_m,
        'initial_residual_rms_m': rep.initial_residual_rms_m,
        'noise_estimate_m': rep.noise_estimate_m, 'iterations': rep.iterations,
        'parameter_names': list(PARAMETER_NAMES),
        'estimate_m': _vec(result.theta),
        'parameter_std_m': _vec(rep.parameter_std_m),
        'truth': None,
    }


def _against_truth(truth_file: Path, result: Any, nominal_platform: Any) -> dict[str, Any]:
    """Return how far the calibration is from the plant the bag was recorded on (mm)."""
    from stewart_model import build_platform, load_params
    from stewart_model.calibration import compare_with_truth, parameter_vector

    truth = build_platform(load_params(truth_file))
    cmp = compare_with_truth(result.platform, truth, nominal_platform)
    error = result.theta - parameter_vector(truth)
    std = np.asarray(result.report.parameter_std_m)
    return {
        'file': str(truth_file),
        'error_m': _vec(error),
        'max_joint_error_mm': 1e3 * cmp['max_joint_error_m'],
        'max_offset_error_mm': 1e3 * cmp['max_offset_error_m'],
        'rms_error_mm': 1e3 * float(np.sqrt(np.mean(error ** 2))),
        'max_true_joint_deviation_mm': 1e3 * cmp['max_true_joint_deviation_m'],
        'max_true_offset_mm': 1e3 * float(np.abs(cmp['true_offset_m']).max()),
        'rms_true_deviation_mm': 1e3 * float(np.sqrt(np.mean(
            (parameter_vector(truth) - parameter_vector(nominal_platform)) ** 2))),
        'max_error_in_std': float(np.max(np.abs(error) / np.where(std > 0, std, np.inf))),
    }


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def format_report(report: dict[str, Any]) -> list[str]:
    """Return the report's main lines for the terminal."""
    cond = report['condition_number']
    lines = [f"{report['samples']} samples ({report['first_stamp_s']:.2f} .. "
             f"{report['last_stamp_s']:.2f} s); tracker noise "
             f"{1e3 * report['tracker_std_m']:.3g} mm / "
             f"{math.degrees(report['tracker_std_rad']):.3g} deg (stated)",
             f"identification Jacobian: rank {report['rank']} of {report['parameters']} "
             f"(directions determined to {1e3 * report['identified_std_m']:g} mm), condition "
             f"number {cond:.4g}" if cond is not None else
             f"identification Jacobian: rank {report['rank']} of {report['parameters']}, "
             'condition number inf',
             f"residual RMS {1e3 * report['residual_rms_m']:.4g} mm (max "
             f"{1e3 * report['residual_max_m']:.4g} mm; nominal platform "
             f"{1e3 * report['initial_residual_rms_m']:.4g} mm)",
             f"parameter std {1e3 * min(report['parameter_std_m']):.3g} .. "
             f"{1e3 * max(report['parameter_std_m']):.3g} mm (a posteriori"
             + (')' if report['full_rank'] else ', of the identified directions only)')]
    if report['unobservable']:
        lines.append('UNIDENTIFIED: ' + '; '.join(report['unobservable']))
    lines.append(f"weakest combination (leg 1): {report['weakest_per_leg'][0]}")
    truth = report.get('truth')
    if truth:
        lines.append(f"recovered vs true ({truth['file']}): joints max "
                     f"{truth['max_joint_error_mm']:.3g} mm, offsets max "
                     f"{truth['max_offset_error_mm']:.3g} mm, RMS {truth['rms_error_mm']:.3g} mm "
                     f"(there was to find: joints max {truth['max_true_joint_deviation_mm']:.3g}"
                     f" mm, offsets max {truth['max_true_offset_mm']:.3g} mm, RMS "
                     f"{truth['rms_true_deviation_mm']:.3g} mm); largest error "
                     f"{truth['max_error_in_std']:.2g} std")
    return lines


def add_parser(sub: Any, formatter: Any = argparse.ArgumentDefaultsHelpFormatter) -> None:
    """Add the ``calibrate`` sub-command to ``stewart-sim``'s sub-parsers."""
    p = sub.add_parser('calibrate', formatter_class=formatter,
                       help='identify joint positions and encoder offsets from a bag with '
                       'tracker poses; write the calibrated platform file', description=__doc__)
    p.add_argument('bag', help='bag directory (with /legs/state and /tracker/pose)')
    p.add_argument('-o', '--output', required=True, metavar='YAML',
                   help='calibrated platform file to write')
    p.add_argument('--nominal', metavar='YAML',
                   help='nominal platform: the start and everything not identified (default: '
                   'the installed platform.yaml)')
    p.add_argument('--report', metavar='JSON',
                   help='report file (default: <output>.report.json)')
    p.add_argument('--every', type=int, default=1,
                   help='use every N-th sample pair (fewer samples, faster)')
    p.add_argument('--identified-std-mm', type=float, default=1e3 * IDENTIFIED_STD_M,
                   help='a direction the data determine worse than this (one std, mm) is '
                   'reported unidentified')
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Run ``stewart-sim calibrate`` (parsed arguments); see the module docstring."""
    from stewart_model.errors import StewartError

    try:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)   # e.g. runs/calibrated.yaml
        report = calibrate_bag(args.bag, args.output, nominal=args.nominal,
                               report_path=args.report, every=args.every,
                               identified_std_m=1e-3 * args.identified_std_mm)
    except (CalibrateError, StewartError, OSError) as err:
        print(f'stewart-sim calibrate: {err}', file=sys.stderr)
        return 1
    for line in format_report(report):
        print(f'[stewart-sim] {line}')
    print(f'calibrated platform: {Path(args.output).resolve()}')
    if not report['full_rank']:
        print('stewart-sim calibrate: the data leave directions unidentified (above); '
              'excite more DOFs', file=sys.stderr)
        return 2
    return 0
