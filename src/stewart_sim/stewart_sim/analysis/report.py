"""The ``analyse`` command and the orchestrator's one call: metrics, tables, figures, regression.

Python API (pure, no rclpy) and the ``analyse`` command::

    analyse BAG [--json OUT.json] [--csv OUT.csv] [--figures DIR]
                [--compare OTHER_BAG [--tolerance TOL] [--field-tolerance TOPIC/FIELD=TOL ...]]

The definitions of the metrics are in :mod:`.metrics` (and docs/BAGS.md).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from stewart_sim.analysis.figures import write_figures
from stewart_sim.analysis.load import load_run, run_parameters
from stewart_sim.analysis.metrics import (DEFAULT_THRESHOLD_M, DEFAULT_THRESHOLD_RAD, compare_bags,
                                          compute_metrics, format_table, write_csv, write_json)
from stewart_sim.bags import BagError
from stewart_sim.trajectory.profiles import MOTION_PROFILE_NAMES

__all__ = ['write_report', 'build_parser', 'main', 'FIGURE_PROCESSES']

#: Processes drawing a run's figures (:func:`~stewart_sim.analysis.figures.write_figures`):
#: two when the machine has two cores, so the drawing, the largest part of an analysis,
#: takes about half its time.
FIGURE_PROCESSES = min(2, os.cpu_count() or 1)


def write_report(bag: str | os.PathLike[str], out_dir: str | os.PathLike[str], *,
                 neutral_height_m: float | None = None, figures: bool = True,
                 timings_s: dict[str, Any] | None = None) -> dict[str, Any]:
    """Analyse a bag into ``out_dir``: ``metrics.json``, ``metrics.csv`` and the figures.

    Returns the metrics dict (with ``figures``: the PNG paths written). ``timings_s``, when
    given, receives the wall time (s) of ``analysis`` (bag read, metrics, files) and
    ``figures``.
    """
    out = Path(out_dir)
    t0 = time.monotonic()
    run = load_run(bag, neutral_height_m)
    metrics = compute_metrics(run)
    t1 = time.monotonic()
    metrics['figures'] = ([str(p) for p in write_figures(run, out, processes=FIGURE_PROCESSES)]
                          if figures else [])
    if _motion_run(bag):                    # playback / washout runs only (docs/MOTION.md)
        _add_fidelity(run, out, metrics, figures)
    t2 = time.monotonic()
    write_json(metrics, out / 'metrics.json')
    write_csv(metrics, out / 'metrics.csv')
    if timings_s is not None:
        timings_s['analysis'] = round(t1 - t0 + time.monotonic() - t2, 3)
        timings_s['figures'] = round(t2 - t1, 3)
    return metrics


def _motion_run(bag: str | os.PathLike[str]) -> bool:
    """Whether the bag's run played a motion (its run.yaml's trajectory profile)."""
    trajectory = (run_parameters(bag) or {}).get('trajectory') or {}
    return trajectory.get('profile') in MOTION_PROFILE_NAMES


def _add_fidelity(run: Any, out: Path, metrics: dict[str, Any], figures: bool) -> None:
    """Add the motion fidelity (and its figures) of a playback / washout run to ``metrics``."""
    # Imported here: the fidelity metrics import scipy.signal and the motion package (most
    # of a second, more than the rest of the analysis), which no other run needs.
    from stewart_sim.analysis.fidelity import fidelity_metrics, write_fidelity_figures

    fidelity = fidelity_metrics(run)
    if fidelity is None:
        return
    if figures:
        metrics['figures'] += [str(p) for p in write_fidelity_figures(fidelity, out)]
    fidelity.pop('_series')
    metrics['fidelity'] = fidelity


def _parse_field_tolerances(entries: Sequence[str]) -> dict[str, float]:
    out = {}
    for entry in entries:
        key, sep, value = entry.rpartition('=')
        if not sep or not key:
            raise ValueError(f"--field-tolerance: expected '/topic/field=TOL', got {entry!r}")
        out[key] = float(value)
    return out


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of the ``analyse`` command."""
    parser = argparse.ArgumentParser(
        prog='analyse', description='Analyse a stewart rosbag2 bag (tracking, coupling, '
        'currents, events), write figures, compare with another bag.')
    parser.add_argument('bag', help='bag directory (rosbag2, MCAP)')
    parser.add_argument('--json', metavar='OUT', help='write the metrics as JSON')
    parser.add_argument('--csv', metavar='OUT', help='write the metrics as CSV')
    parser.add_argument('--figures', metavar='DIR', help='write figures (a)-(d) as PNG')
    parser.add_argument('--compare', metavar='OTHER_BAG',
                        help='regression: compare every numeric field with OTHER_BAG')
    parser.add_argument('--tolerance', type=float, default=1e-9,
                        help='absolute tolerance of --compare (field units; default 1e-9)')
    parser.add_argument('--field-tolerance', action='append', default=[], metavar='T/F=TOL',
                        help="per-field tolerance, e.g. '/legs/currents/total_a=1e-6' "
                        '(repeatable)')
    parser.add_argument('--compare-json', metavar='OUT', help='write the comparison as JSON')
    parser.add_argument('--no-match-rates', action='store_true',
                        help='--compare: do not decimate a topic recorded at a higher rate '
                        'in one bag to the other bag\'s stamps (then a 1 kHz run and the '
                        '100 Hz reference bags differ in their stamps)')
    parser.add_argument('--neutral-height-m', type=float, default=None,
                        help='neutral height z_p0 (m); default from the bag or the model')
    parser.add_argument('--threshold-m', type=float, default=DEFAULT_THRESHOLD_M,
                        help='peak-to-peak above which a linear DOF counts as demanded (m)')
    parser.add_argument('--threshold-deg', type=float, default=math.degrees(DEFAULT_THRESHOLD_RAD),
                        help='peak-to-peak above which an angular DOF counts as demanded (deg)')
    parser.add_argument('--quiet', action='store_true', help='no table on stdout')
    return parser


def main(argv: list[str] | None = None) -> int:
    """``analyse`` command: metrics table, JSON/CSV, figures, optional regression comparison.

    Exit status: 0 on success, 1 when ``--compare`` finds a difference, 2 on an error.
    """
    args = build_parser().parse_args(argv)
    from stewart_sim.bags import ensure_readable

    try:
        # A killed recorder's bag (no metadata.yaml) is recovered first, with a notice.
        ensure_readable(args.bag, notice=lambda text: print(text, file=sys.stderr))
        if args.compare:
            ensure_readable(args.compare, notice=lambda text: print(text, file=sys.stderr))
        run = load_run(args.bag, args.neutral_height_m)
        metrics = compute_metrics(run, threshold_m=args.threshold_m,
                                  threshold_rad=math.radians(args.threshold_deg))
        if args.figures:
            metrics['figures'] = [str(p) for p in write_figures(run, args.figures,
                                                                processes=FIGURE_PROCESSES)]
        if args.json:
            write_json(metrics, args.json)
        if args.csv:
            write_csv(metrics, args.csv)
        if not args.quiet:
            print(format_table(metrics))
        if args.compare:
            report = compare_bags(args.bag, args.compare, tolerance=args.tolerance,
                                  field_tolerances=_parse_field_tolerances(args.field_tolerance),
                                  match_rates=not args.no_match_rates)
            print(report.format(only_failures=True))
            if args.compare_json:
                Path(args.compare_json).write_text(json.dumps(report.to_dict(), indent=2) + '\n')
            return 0 if report.passed else 1
    except (BagError, ValueError, OSError) as err:
        print(f'analyse: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
