"""Analysis of stewart bags: tracking, coupling, currents, events, figures and regression.

Python API (pure, no rclpy) and the ``analyse`` command::

    analyse BAG [--json OUT.json] [--csv OUT.csv] [--figures DIR]
                [--compare OTHER_BAG [--tolerance TOL] [--field-tolerance TOPIC/FIELD=TOL ...]]

Definitions (also in docs/BAGS.md). Pose DOFs are ``x, y, z`` (m; z is the heave from the
neutral height) and ``roll, pitch, yaw`` (rad, ``R = Rz Ry Rx``), of the platform centre p.
Demanded and true motion are aligned by header stamp (exact matches; linear interpolation of
the true motion onto the demand stamps when stamps differ, as in realtime mode).

* tracking error ``e_j = true_j - demand_j`` (angles wrapped to [-pi, pi)); RMS and max |e_j|.
* motion start: the first aligned sample whose demand differs from the first demand (the end
  of the profile's ``start_delay_s`` hold); the **settled pose** is the true pose of the sample
  before it (the last one of the hold, the demand still at its first value). With no hold
  (the demand moves from its first sample) the first sample is the reference
  (``settled_reference`` false).
* static offset of DOF j: settled true pose minus the demand there (``static_offset``): what
  a kinematic error does with the platform at rest, reported apart from the coupling.
* excursion of a demand: its value minus its first value; of the true motion: its value minus
  the settled pose, from the motion start on (so neither the static offset nor the start
  transient in the hold, e.g. a plant starting at rest away from its equilibrium, counts).
* demanded DOFs: those whose demanded peak-to-peak exceeds a threshold (1 mm, 0.1 deg).
* amplitude ``A_j`` of a demanded DOF: peak |demanded excursion|; the main demanded DOF is the
  one with the largest ``A_j / threshold_j``.
* coupled motion of an undemanded DOF k: ``C_k`` = peak |true excursion_k| (``peak_excursion``).
  ``coupled %`` = ``C_k / A_ref x 100`` (``percent``) with ``A_ref`` the largest amplitude of a
  demanded DOF of the same kind (linear with linear, angular with angular); null when no DOF of
  that kind is demanded. The cross-kind ratio to the main DOF is given as mm/deg (e.g. sway per
  degree of roll) or deg/mm. The measure before issue #12, peak |true - true[0]| over the whole
  bag (static offset and start transient included), is kept as ``peak_from_first_sample`` and
  ``percent_from_first_sample``.
* currents: per leg RMS of the feedforward, feedback and total current; peak |total current|;
  peak |leg force| (LegState.force_n).
* saturation events: rising edges of ``ActuatorCurrents.saturated`` per leg; saturated steps:
  control steps with at least one saturated leg.
* watchdog events: increments of ``PlantStatus.watchdog_trips`` (a first sample > 0 counts).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from stewart_model.feedforward import FEEDFORWARD_MODELS
from stewart_model.kinematics import DOF_NAMES as _MODEL_DOF_NAMES
from stewart_model.rotations import wrap_angle
from stewart_sim.bag_io import BagError, bag_custom_data, read_messages
from stewart_ros.names import (TOPIC_CONTROLLER_STATUS, TOPIC_CURRENTS, TOPIC_DEMAND,
                               TOPIC_LEG_STATE, TOPIC_PLANT_STATUS, TOPIC_TRUE_MOTION)

__all__ = [
    'DOF_NAMES', 'LINEAR_DOFS', 'ANGULAR_DOFS', 'TOPIC_DEMAND', 'TOPIC_TRUE_MOTION',
    'TOPIC_CURRENTS', 'TOPIC_LEG_STATE', 'TOPIC_PLANT_STATUS', 'TOPIC_CONTROLLER_STATUS',
    'MotionSeries', 'CurrentSeries', 'LegSeries', 'StatusSeries', 'RunData', 'load_run',
    'align', 'compute_metrics', 'format_table', 'metrics_rows', 'write_json', 'write_csv',
    'write_figures', 'compare_figure', 'FieldDiff', 'CompareReport', 'compare_bags',
    'write_report', 'main',
]

Array = NDArray[np.float64]

# The topic names' one home (stewart_ros.names imports no rclpy, so analysis runs without ROS).
ANALYSED_TOPICS = (TOPIC_DEMAND, TOPIC_TRUE_MOTION, TOPIC_CURRENTS, TOPIC_LEG_STATE,
                   TOPIC_PLANT_STATUS, TOPIC_CONTROLLER_STATUS)

DOF_NAMES = _MODEL_DOF_NAMES                   # the model's (one home)
LINEAR_DOFS = (0, 1, 2)
ANGULAR_DOFS = (3, 4, 5)
DEFAULT_THRESHOLD_M = 1e-3
DEFAULT_THRESHOLD_RAD = math.radians(0.1)
NEUTRAL_HEIGHT_KEY = 'stewart/neutral_height_m'
N_LEGS = 6


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------
@dataclass
class MotionSeries:
    """PlatformMotion samples: stamps (ns), pose (N, 6) (x, y, heave, roll, pitch, yaw), twist."""

    stamp_ns: NDArray[np.int64]
    pose: Array
    twist: Array

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class CurrentSeries:
    """ActuatorCurrents samples (one per control step after de-duplication), (N, 6) arrays."""

    stamp_ns: NDArray[np.int64]
    step: NDArray[np.int64]
    total_a: Array
    feedforward_a: Array
    feedback_a: Array
    saturated: NDArray[np.bool_]
    demanded_force_n: Array
    feedforward_model: list[str]

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class LegSeries:
    """LegState samples: stamps (ns), length (m), velocity (m/s), force (N), (N, 6) arrays."""

    stamp_ns: NDArray[np.int64]
    length_m: Array
    velocity_m_s: Array
    force_n: Array

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class StatusSeries:
    """Counters of a status topic over time: stamps (ns) and named integer columns."""

    stamp_ns: NDArray[np.int64]
    values: dict[str, NDArray[np.int64]]

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class RunData:
    """Everything the analysis reads from one bag."""

    path: Path
    neutral_height_m: float
    demand: MotionSeries
    true: MotionSeries
    currents: CurrentSeries
    legs: LegSeries
    plant_status: StatusSeries
    controller_status: StatusSeries

    @property
    def t0_ns(self) -> int:
        """Time origin of the figures: the first stamp of the demand (else of anything)."""
        for series in (self.demand, self.true, self.currents, self.legs):
            if len(series):
                return int(series.stamp_ns[0])
        return 0


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _dedupe(stamps: list[int]) -> NDArray[np.int64]:
    """Return the indices keeping the last message of each stamp, sorted by stamp.

    The plant re-publishes while waiting, so a stamp can come more than once.
    """
    last: dict[int, int] = {}
    for i, s in enumerate(stamps):
        last[s] = i
    return np.array([last[s] for s in sorted(last)], dtype=np.int64)


def _rpy(quat_xyzw: Array) -> Array:
    from stewart_model.rotations import rpy_from_quaternion

    if len(quat_xyzw) == 0:
        return np.zeros((0, 3))
    norm = np.linalg.norm(quat_xyzw, axis=-1, keepdims=True)
    bad = ~np.isfinite(norm[:, 0]) | (norm[:, 0] < 1e-9)
    q = np.where(bad[:, None], np.array([0.0, 0.0, 0.0, 1.0]), quat_xyzw)
    rpy = rpy_from_quaternion(q)
    rpy[bad] = np.nan
    return rpy


def _motion(msgs: list[Any], neutral_height_m: float) -> MotionSeries:
    stamps = [_stamp(m) for m in msgs]
    keep = _dedupe(stamps)
    msgs = [msgs[i] for i in keep]
    n = len(msgs)
    pos = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in msgs]
                   ).reshape(n, 3)
    quat = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                      m.pose.orientation.w] for m in msgs]).reshape(n, 4)
    twist = np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z,
                       m.twist.angular.x, m.twist.angular.y, m.twist.angular.z] for m in msgs]
                     ).reshape(n, 6)
    pos[:, 2] -= neutral_height_m
    return MotionSeries(np.array([stamps[i] for i in keep], dtype=np.int64),
                        np.hstack([pos, _rpy(quat)]), twist)


def _arr(msgs: list[Any], name: str, dtype: Any = float) -> Any:
    return np.array([np.asarray(getattr(m, name), dtype=dtype) for m in msgs],
                    dtype=dtype).reshape(len(msgs), N_LEGS)


def _currents(msgs: list[Any]) -> CurrentSeries:
    # One command per control step: keep the last message of each step (re-sends are equal).
    last: dict[int, int] = {}
    for i, m in enumerate(msgs):
        last[int(m.step)] = i
    keep = [last[s] for s in sorted(last)]
    msgs = [msgs[i] for i in keep]
    return CurrentSeries(
        np.array([_stamp(m) for m in msgs], dtype=np.int64),
        np.array([int(m.step) for m in msgs], dtype=np.int64),
        _arr(msgs, 'total_a'), _arr(msgs, 'feedforward_a'), _arr(msgs, 'feedback_a'),
        _arr(msgs, 'saturated', bool), _arr(msgs, 'demanded_force_n'),
        [str(m.feedforward_model) for m in msgs])


def _legs(msgs: list[Any]) -> LegSeries:
    keep = _dedupe([_stamp(m) for m in msgs])
    msgs = [msgs[i] for i in keep]
    return LegSeries(np.array([_stamp(m) for m in msgs], dtype=np.int64),
                     _arr(msgs, 'length_m'), _arr(msgs, 'velocity_m_s'), _arr(msgs, 'force_n'))


def _status(msgs: list[Any], names: Sequence[str]) -> StatusSeries:
    return StatusSeries(np.array([_stamp(m) for m in msgs], dtype=np.int64),
                        {n: np.array([int(getattr(m, n)) for m in msgs], dtype=np.int64)
                         for n in names})


def default_neutral_height_m(bag: str | os.PathLike[str] | None = None) -> float:
    """Neutral height z_p0 (m): the bag's ``custom_data`` entry, else the model's default."""
    if bag is not None:
        try:
            value = bag_custom_data(bag).get(NEUTRAL_HEIGHT_KEY)
            if value is not None:
                return float(value)
        except (BagError, ValueError):
            pass
    from stewart_model.params import default_params

    return float(default_params().geometry.neutral_height_m)


def load_run(bag: str | os.PathLike[str], neutral_height_m: float | None = None) -> RunData:
    """Read the analysed topics of a bag into arrays (missing topics give empty series).

    Parameters
    ----------
    bag
        Bag directory.
    neutral_height_m
        z_p0 (m) subtracted from the absolute z of PlatformMotion; default
        :func:`default_neutral_height_m`.
    """
    if neutral_height_m is None:
        neutral_height_m = default_neutral_height_m(bag)
    by_topic: dict[str, list[Any]] = {t: [] for t in ANALYSED_TOPICS}
    for m in read_messages(bag, ANALYSED_TOPICS):
        by_topic[m.topic].append(m.msg)
    return RunData(
        Path(bag), float(neutral_height_m),
        _motion(by_topic[TOPIC_DEMAND], neutral_height_m),
        _motion(by_topic[TOPIC_TRUE_MOTION], neutral_height_m),
        _currents(by_topic[TOPIC_CURRENTS]), _legs(by_topic[TOPIC_LEG_STATE]),
        _status(by_topic[TOPIC_PLANT_STATUS], ('mode', 'watchdog_trips', 'rejected_commands')),
        _status(by_topic[TOPIC_CONTROLLER_STATUS], ('saturation_events', 'rejected_demands')))


# --------------------------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------------------------
def align(a_ns: NDArray[np.int64], a: Array, b_ns: NDArray[np.int64],
          b: Array) -> tuple[NDArray[np.int64], Array, Array]:
    """Align two sampled signals by stamp.

    Exact stamp matches are used when they cover at least half of the shorter series (lockstep:
    everything is stamped t_k); otherwise ``b`` is linearly interpolated onto the stamps of
    ``a`` inside their common time span (realtime mode).

    Returns
    -------
    stamps_ns, a_aligned, b_aligned
    """
    if len(a_ns) == 0 or len(b_ns) == 0:
        return np.zeros(0, np.int64), a[:0], b[:0]
    common, ia, ib = np.intersect1d(a_ns, b_ns, assume_unique=True, return_indices=True)
    if len(common) >= 0.5 * min(len(a_ns), len(b_ns)):
        return common, a[ia], b[ib]
    inside = (a_ns >= b_ns[0]) & (a_ns <= b_ns[-1])
    t = a_ns[inside]
    tb = (b_ns - b_ns[0]).astype(float)
    ta = (t - b_ns[0]).astype(float)
    b_interp = np.column_stack([np.interp(ta, tb, b[:, j]) for j in range(b.shape[1])]) \
        if len(t) else b[:0]
    return t, a[inside], b_interp


def _rms(x: Array, axis: int = 0) -> Array:
    return np.sqrt(np.mean(np.square(x), axis=axis)) if len(x) else np.full(x.shape[1:], np.nan)


def _peak(x: Array, axis: int = 0) -> Array:
    return np.max(np.abs(x), axis=axis) if len(x) else np.full(x.shape[1:], np.nan)


def _num(x: Any) -> float | None:
    """JSON-friendly float (None for NaN)."""
    x = float(x)
    return None if not math.isfinite(x) else x


def _rising_edges(flags: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Count of False->True transitions per column (a first True counts)."""
    if len(flags) == 0:
        return np.zeros(flags.shape[1:], np.int64)
    prev = np.vstack([np.zeros((1,) + flags.shape[1:], bool), flags[:-1]])
    return np.sum(flags & ~prev, axis=0).astype(np.int64)


def _settled_index(demand: Array, tol: float = 1e-12) -> tuple[int, bool]:
    """(index of the settled pose, whether the demand moves at all).

    The settled pose is the last sample before the demand leaves its first value by more than
    ``tol`` (m or rad); 0 when the demand moves from its first sample or never moves.
    """
    if len(demand) < 2:
        return 0, False
    moved = np.nonzero(np.any(np.abs(demand - demand[0]) > tol, axis=1))[0]
    if len(moved) == 0:
        return 0, False
    return int(moved[0]) - 1, True


#: PlantStatus.MODE_SAFE_STATE (the analysis reads bags without the message classes; a test
#: holds the two equal).
PLANT_MODE_SAFE_STATE = 2


def _scaled(value: float, angular: bool) -> tuple[float, str]:
    """``value`` (m or rad) in the unit the tables show: mm or deg."""
    return (value * math.degrees(1.0), 'deg') if angular else (value * 1e3, 'mm')


def _tracking_metrics(err: Array) -> dict[str, Any]:
    """RMS and max |error| of each DOF (m, rad and mm, deg)."""
    tracking: dict[str, Any] = {}
    rms, peak = _rms(err), _peak(err)
    for j, name in enumerate(DOF_NAMES):
        angular = j in ANGULAR_DOFS
        entry = {'unit': 'rad' if angular else 'm', 'rms_error': _num(rms[j]),
                 'max_abs_error': _num(peak[j])}
        unit = _scaled(0.0, angular)[1]
        entry[f'rms_error_{unit}'] = _num(_scaled(rms[j], angular)[0])
        entry[f'max_abs_error_{unit}'] = _num(_scaled(peak[j], angular)[0])
        tracking[name] = entry
    return tracking


def _coupling_metrics(out: dict[str, Any], stamps: NDArray[np.int64], dem: Array, tru: Array,
                      t0: int, threshold_m: float, threshold_rad: float) -> None:
    """Demanded DOFs, the main DOF, static offset and coupled motion into ``out``.

    Coupled motion of an undemanded DOF is measured from the settled pose at motion start
    (``true - true(settled)``); the static offset ``true - demand`` there is reported apart;
    the old whole-bag measure stays as ``*_from_first_sample``.
    """
    thresholds = np.array([threshold_m] * 3 + [threshold_rad] * 3)
    settled, moves = _settled_index(dem)
    if len(dem):
        dem_exc = dem - dem[0]
        dem_exc[:, 3:] = wrap_angle(dem_exc[:, 3:])
        tru_exc = tru[settled:] - tru[settled]
        tru_exc[:, 3:] = wrap_angle(tru_exc[:, 3:])
        first_exc = tru - tru[0]
        first_exc[:, 3:] = wrap_angle(first_exc[:, 3:])
        offset = tru[settled] - dem[settled]
        offset[3:] = wrap_angle(offset[3:])
        ptp = np.ptp(dem, axis=0)
        amp = _peak(dem_exc)
        true_peak = _peak(tru_exc)
        first_peak = _peak(first_exc)
        out['motion_start_s'] = _num((stamps[settled + 1] - t0) * 1e-9) if moves else None
    else:
        ptp = amp = true_peak = first_peak = offset = np.full(6, np.nan)
        out['motion_start_s'] = None
    out['settled_reference'] = bool(settled > 0)
    out['settled_time_s'] = _num((stamps[settled] - t0) * 1e-9) if len(dem) else None
    static: dict[str, Any] = {}
    for j, name in enumerate(DOF_NAMES):
        angular = j in ANGULAR_DOFS
        value, unit = _scaled(offset[j], angular)
        static[name] = {'value': _num(offset[j]), 'unit': 'rad' if angular else 'm',
                        f'value_{unit}': _num(value)}
    out['static_offset'] = static
    demanded = [j for j in range(6) if np.isfinite(ptp[j]) and ptp[j] > thresholds[j]]
    out['demanded_dofs'] = [DOF_NAMES[j] for j in demanded]
    main = max(demanded, key=lambda j: amp[j] / thresholds[j]) if demanded else None
    out['main_dof'] = DOF_NAMES[main] if main is not None else None
    out['amplitudes'] = {DOF_NAMES[j]: {'value': _num(amp[j]),
                                        'unit': 'rad' if j in ANGULAR_DOFS else 'm'}
                         for j in demanded}
    coupling: dict[str, Any] = {}
    for k in range(6):
        if k in demanded or main is None:
            continue
        angular = k in ANGULAR_DOFS
        same_kind = [j for j in demanded if (j in ANGULAR_DOFS) == angular]
        ref = max(same_kind, key=lambda j: amp[j]) if same_kind else None
        entry: dict[str, Any] = {
            'peak_excursion': _num(true_peak[k]), 'unit': 'rad' if angular else 'm',
            'reference_dof': DOF_NAMES[ref] if ref is not None else None,
            'percent': _num(true_peak[k] / amp[ref] * 100.0) if ref is not None else None,
            'peak_from_first_sample': _num(first_peak[k]),
            'percent_from_first_sample': _num(first_peak[k] / amp[ref] * 100.0)
            if ref is not None else None,
        }
        main_angular = main in ANGULAR_DOFS
        if angular != main_angular:  # cross-kind ratio to the main DOF, e.g. sway per deg roll
            if angular:
                entry['per_main'] = _num(math.degrees(true_peak[k]) / (amp[main] * 1e3))
                entry['per_main_unit'] = 'deg/mm'
            else:
                entry['per_main'] = _num(true_peak[k] * 1e3 / math.degrees(amp[main]))
                entry['per_main_unit'] = 'mm/deg'
        coupling[DOF_NAMES[k]] = entry
    out['coupling'] = coupling


def _leg_metrics(out: dict[str, Any], run: RunData, t0: int) -> None:
    """Per-leg current and force figures, saturation and the models used, into ``out``."""
    cur, legs = run.currents, run.legs
    sat_edges = _rising_edges(cur.saturated)
    ff_rms, fb_rms, tot_rms = _rms(cur.feedforward_a), _rms(cur.feedback_a), _rms(cur.total_a)
    peak_i, peak_f = _peak(cur.total_a), _peak(legs.force_n)
    peak_fd = _peak(cur.demanded_force_n)
    out['legs'] = {
        f'leg_{i + 1}': {
            'feedforward_rms_a': _num(ff_rms[i]), 'feedback_rms_a': _num(fb_rms[i]),
            'total_rms_a': _num(tot_rms[i]), 'peak_total_a': _num(peak_i[i]),
            'peak_force_n': _num(peak_f[i]), 'peak_demanded_force_n': _num(peak_fd[i]),
            'saturation_events': int(sat_edges[i]),
            'saturated_steps': int(np.sum(cur.saturated[:, i])) if len(cur) else 0,
        } for i in range(N_LEGS)}
    any_sat = cur.saturated.any(axis=1) if len(cur) else np.zeros(0, bool)
    first = int(np.argmax(any_sat)) if any_sat.any() else None
    out['saturation'] = {
        'steps': int(any_sat.sum()), 'events': int(sat_edges.sum()),
        'first_time_s': _num((cur.stamp_ns[first] - t0) * 1e-9) if first is not None else None,
    }
    out['feedforward_models'] = sorted(set(cur.feedforward_model))


def _status_metrics(out: dict[str, Any], run: RunData, t0: int) -> None:
    """Watchdog trips, safe-state samples and rejections from the statuses, into ``out``."""
    ps = run.plant_status
    trips = ps.values['watchdog_trips']
    if len(ps):
        inc = np.diff(np.concatenate([[0], trips]))
        idx = np.nonzero(inc > 0)[0]
        times = [_num((ps.stamp_ns[i] - t0) * 1e-9) for i in idx]
        count = int(np.sum(inc[inc > 0]))
    else:
        times, count = [], 0
    out['watchdog'] = {
        'trips': count, 'event_times_s': times,
        'safe_state_samples': int(np.sum(ps.values['mode'] == PLANT_MODE_SAFE_STATE))
        if len(ps) else 0,
        'rejected_commands': int(ps.values['rejected_commands'].max()) if len(ps) else 0}
    cs = run.controller_status
    out['controller'] = {
        'saturation_events': int(cs.values['saturation_events'].max()) if len(cs) else None,
        'rejected_demands': int(cs.values['rejected_demands'].max()) if len(cs) else None,
    }


def compute_metrics(run: RunData, *, threshold_m: float = DEFAULT_THRESHOLD_M,
                    threshold_rad: float = DEFAULT_THRESHOLD_RAD) -> dict[str, Any]:
    """Compute the metrics of a run (definitions in the module docstring).

    Returns
    -------
    dict
        JSON-ready: ``tracking``, ``coupling``, ``legs``, ``saturation``, ``watchdog``, ...;
        lengths in m (and mm), angles in rad (and deg), currents in A, forces in N.
    """
    t0 = run.t0_ns
    out: dict[str, Any] = {
        'bag': str(run.path), 'neutral_height_m': run.neutral_height_m,
        'samples': {'demand': len(run.demand), 'true_motion': len(run.true),
                    'currents': len(run.currents), 'leg_state': len(run.legs),
                    'plant_status': len(run.plant_status),
                    'controller_status': len(run.controller_status)},
    }
    ends = [s.stamp_ns[-1] for s in (run.demand, run.true, run.currents, run.legs) if len(s)]
    out['duration_s'] = _num((max(ends) - t0) * 1e-9) if ends else 0.0
    stamps, dem, tru = align(run.demand.stamp_ns, run.demand.pose, run.true.stamp_ns,
                             run.true.pose)
    out['samples']['aligned_motion'] = len(stamps)
    err = tru - dem
    err[:, 3:] = wrap_angle(err[:, 3:])
    out['tracking'] = _tracking_metrics(err)
    _coupling_metrics(out, stamps, dem, tru, t0, threshold_m, threshold_rad)
    _leg_metrics(out, run, t0)
    _status_metrics(out, run, t0)
    return out


def metrics_rows(metrics: Mapping[str, Any]) -> list[tuple[str, str, str, Any, str]]:
    """Flatten metrics into ``(section, item, metric, value, unit)`` rows (CSV and table)."""
    rows: list[tuple[str, str, str, Any, str]] = []
    for dof, e in metrics['tracking'].items():
        ang = e['unit'] == 'rad'
        rows += [('tracking', dof, 'rms_error', e['rms_error'], e['unit']),
                 ('tracking', dof, 'max_abs_error', e['max_abs_error'], e['unit'])]
        u = 'deg' if ang else 'mm'
        rows += [('tracking', dof, f'rms_error_{u}', e[f'rms_error_{u}'], u),
                 ('tracking', dof, f'max_abs_error_{u}', e[f'max_abs_error_{u}'], u)]
    for dof, e in metrics.get('static_offset', {}).items():
        rows.append(('static_offset', dof, 'value', e['value'], e['unit']))
    for dof, e in metrics['coupling'].items():
        rows.append(('coupling', dof, 'peak_excursion', e['peak_excursion'], e['unit']))
        rows.append(('coupling', dof, 'percent', e['percent'], '%'))
        if 'peak_from_first_sample' in e:
            rows.append(('coupling', dof, 'peak_from_first_sample',
                         e['peak_from_first_sample'], e['unit']))
            rows.append(('coupling', dof, 'percent_from_first_sample',
                         e['percent_from_first_sample'], '%'))
        if 'per_main' in e:
            rows.append(('coupling', dof, 'per_main', e['per_main'], e['per_main_unit']))
    for leg, e in metrics['legs'].items():
        for k, v in e.items():
            unit = 'A' if k.endswith('_a') else 'N' if k.endswith('_n') else '1'
            rows.append(('legs', leg, k, v, unit))
    rows += [('saturation', 'all', 'steps', metrics['saturation']['steps'], '1'),
             ('saturation', 'all', 'events', metrics['saturation']['events'], '1'),
             ('watchdog', 'plant', 'trips', metrics['watchdog']['trips'], '1')]
    return rows


def _fmt(v: Any) -> str:
    if v is None:
        return '-'
    if isinstance(v, float):
        return f'{v:.4g}'
    return str(v)


def _columns(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """Lines of a fixed-width table: each column as wide as its widest cell, two spaces apart.

    The first column is left-aligned (names), the others right-aligned (numbers).
    """
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows)]

    def line(cells: Sequence[str]) -> str:
        return '  '.join(str(c).ljust(w) if i == 0 else str(c).rjust(w)
                         for i, (c, w) in enumerate(zip(cells, widths))).rstrip()
    return [line(header)] + [line(r) for r in rows]


def format_table(metrics: Mapping[str, Any]) -> str:
    """Human-readable summary of :func:`compute_metrics`' result, in fixed-width columns."""
    lines = [f"bag: {metrics['bag']}  duration: {_fmt(metrics['duration_s'])} s  "
             f"demanded: {', '.join(metrics['demanded_dofs']) or 'none'}  "
             f"main: {metrics['main_dof'] or '-'}", '']
    rows: list[tuple[str, ...]] = []      # one table's rows (the tables differ in width)
    for dof, e in metrics['tracking'].items():
        u = 'deg' if e['unit'] == 'rad' else 'mm'
        rows.append((dof, u, _fmt(e[f'rms_error_{u}']), _fmt(e[f'max_abs_error_{u}'])))
    lines += _columns(('DOF', 'unit', 'RMS error', 'max |error|'), rows)
    if metrics.get('static_offset'):
        off = metrics['static_offset']
        parts = [f"{d} {_fmt(e.get('value_deg', e.get('value_mm')))} "
                 f"{'deg' if e['unit'] == 'rad' else 'mm'}" for d, e in off.items()]
        lines += ['', f"static offset at the settled pose (t = "
                      f"{_fmt(metrics.get('settled_time_s'))} s): " + ', '.join(parts)]
    if metrics['coupling']:
        rows = []
        for dof, e in metrics['coupling'].items():
            ang = e['unit'] == 'rad'
            peak = (_scaled(e['peak_excursion'], ang)[0]
                    if e['peak_excursion'] is not None else None)
            per = (f"{_fmt(e.get('per_main'))} {e.get('per_main_unit', '')}"
                   if 'per_main' in e else '-')
            rows.append((dof, 'deg' if ang else 'mm', _fmt(peak), _fmt(e['percent']), per))
        lines += ['', 'coupled motion, from the settled pose at motion start:']
        lines += _columns(('DOF', 'unit', 'peak', '% of demand', 'per main DOF'), rows)
    rows = [(leg, _fmt(e['feedforward_rms_a']), _fmt(e['feedback_rms_a']),
             _fmt(e['total_rms_a']), _fmt(e['peak_total_a']), _fmt(e['peak_force_n']),
             str(e['saturation_events'])) for leg, e in metrics['legs'].items()]
    lines += ['']
    lines += _columns(('leg', 'I_ff RMS (A)', 'I_fb RMS (A)', 'I RMS (A)', 'I peak (A)',
                       'F peak (N)', 'saturation events'), rows)
    lines += ['', f"saturation: {metrics['saturation']['steps']} steps, "
                  f"{metrics['saturation']['events']} events; watchdog trips: "
                  f"{metrics['watchdog']['trips']}"]
    return '\n'.join(lines)


def write_json(metrics: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write the metrics as JSON (NaN as null)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(metrics, indent=2, allow_nan=False) + '\n', encoding='utf-8')
    return p


def write_csv(metrics: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write the metrics as CSV rows ``section,item,metric,value,unit``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open('w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(['section', 'item', 'metric', 'value', 'unit'])
        for row in metrics_rows(metrics):
            w.writerow([row[0], row[1], row[2], '' if row[3] is None else row[3], row[4]])
    return p


# --------------------------------------------------------------------------------------------
# Figures (paper Figures 3a-d / 4a-d layout)
# --------------------------------------------------------------------------------------------
def _plt() -> Any:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


_COLORS = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red', 'tab:purple', 'tab:brown')


def _time_s(stamps: NDArray[np.int64], t0: int) -> Array:
    return ((stamps - t0) * 1e-9).astype(np.float64, copy=False)    # float64 already: no copy


def write_figures(run: RunData, out_dir: str | os.PathLike[str], *, dpi: int = 120,
                  prefix: str = '') -> list[Path]:
    """Write the four figures of a run as PNG, in the layout of the paper's Figures 3/4.

    (a) pose of the platform centre vs time (translations mm, rotations deg; demand dotted),
    (b) velocities (mm/s, deg/s; demand dotted), (c) leg forces (N), (d) currents: total,
    feedforward and feedback (A).

    Returns
    -------
    list of Path
        ``fig_a_pose.png``, ``fig_b_velocity.png``, ``fig_c_leg_forces.png``,
        ``fig_d_currents.png`` in ``out_dir``.
    """
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = run.t0_ns
    td, tt = _time_s(run.demand.stamp_ns, t0), _time_s(run.true.stamp_ns, t0)
    paths = []
    title = run.path.name

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        path = out / f'{prefix}{name}'
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)

    for name, series_attr, units, scales, label in (
            ('fig_a_pose.png', 'pose', ('mm', 'deg'), (1e3, math.degrees(1.0)), 'Pose'),
            ('fig_b_velocity.png', 'twist', ('mm/s', 'deg/s'), (1e3, math.degrees(1.0)),
             'Velocity')):
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for row, (dofs, unit, scale) in enumerate(((LINEAR_DOFS, units[0], scales[0]),
                                                   (ANGULAR_DOFS, units[1], scales[1]))):
            ax = axes[row]
            for j in dofs:
                c = _COLORS[j]
                sym = DOF_NAMES[j] if series_attr == 'pose' else f'd{DOF_NAMES[j]}/dt'
                if len(tt):
                    ax.plot(tt, getattr(run.true, series_attr)[:, j] * scale, color=c,
                            label=f'{sym} true')
                if len(td):
                    ax.plot(td, getattr(run.demand, series_attr)[:, j] * scale, color=c,
                            linestyle=':', label=f'{sym} demanded')
            kind = 'translation' if row == 0 else 'rotation'
            if series_attr == 'twist':
                kind = 'linear velocity' if row == 0 else 'angular velocity'
            ax.set_ylabel(f'{kind} ({unit})')
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, ncol=3, loc='best')
        axes[-1].set_xlabel('time (s)')
        axes[0].set_title(f'{label} of the platform centre — {title}')
        save(fig, name)

    fig, ax = plt.subplots(figsize=(8, 4))
    tl = _time_s(run.legs.stamp_ns, t0)
    for i in range(N_LEGS):
        if len(tl):
            ax.plot(tl, run.legs.force_n[:, i], color=_COLORS[i], label=f'leg {i + 1}')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('leg force (N)')
    ax.set_title(f'Leg forces — {title}')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    save(fig, 'fig_c_leg_forces.png')

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    tc = _time_s(run.currents.stamp_ns, t0)
    for ax, attr, what in zip(axes, ('total_a', 'feedforward_a', 'feedback_a'),
                              ('total', 'feedforward', 'feedback')):
        for i in range(N_LEGS):
            if len(tc):
                ax.plot(tc, getattr(run.currents, attr)[:, i], color=_COLORS[i],
                        label=f'leg {i + 1}')
        ax.set_ylabel(f'{what} current (A)')
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=6)
    axes[0].set_title(f'Motor currents — {title}')
    axes[-1].set_xlabel('time (s)')
    save(fig, 'fig_d_currents.png')
    return paths


#: One colour per feedforward model in comparison figures (every model of the one list).
MODEL_COLORS = {'none': 'tab:gray', 'rigid': 'tab:red', 'enhanced': 'tab:blue',
                'enhanced_paper': 'tab:purple', 'exact': 'tab:green'}
assert set(MODEL_COLORS) == set(FEEDFORWARD_MODELS)
#: One line style (and bar hatch) per coupling-compensation setting.
COMPENSATION_STYLES = {False: ('-', ''), True: ('--', '//')}


def _run_model(run: RunData) -> str | None:
    """Return the feedforward model a run used most (from its ActuatorCurrents)."""
    models = list(run.currents.feedforward_model)
    return max(set(models), key=models.count) if models else None


def compare_figure(bags: Sequence[str | os.PathLike[str] | RunData], labels: Sequence[str],
                   out: str | os.PathLike[str], *, neutral_height_m: float | None = None,
                   compensated: Sequence[bool] | None = None, dpi: int = 120) -> Path:
    """Compare several runs of one manoeuvre (e.g. feedforward models, compensation on/off).

    Panels: the main demanded DOF (of the first run) true vs time with the demand dotted;
    its tracking error; the coupled motion of the undemanded DOFs (peak, per run); the RMS
    feedback current per leg on a log scale (the total is nearly the same for every model;
    the feedback is what the model leaves to the PID). Each feedforward model has its colour
    (:data:`MODEL_COLORS`, the model read from the run), each compensation setting its line
    style and bar hatch (``compensated``: one flag per run, default all off).
    """
    if len(bags) != len(labels):
        raise ValueError(f'{len(bags)} bags but {len(labels)} labels')
    comp = [False] * len(bags) if compensated is None else [bool(c) for c in compensated]
    if len(comp) != len(bags):
        raise ValueError(f'{len(bags)} bags but {len(comp)} compensation flags')
    runs = [b if isinstance(b, RunData) else load_run(b, neutral_height_m) for b in bags]
    metrics = [compute_metrics(r) for r in runs]
    main_name = metrics[0]['main_dof'] or 'z'
    j = DOF_NAMES.index(main_name)
    scale, unit = (math.degrees(1.0), 'deg') if j in ANGULAR_DOFS else (1e3, 'mm')
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    ax_pose, ax_err, ax_coup, ax_cur = axes.ravel()
    width = 0.8 / len(runs)
    for k, (run, label) in enumerate(zip(runs, labels)):
        c = MODEL_COLORS.get(_run_model(run) or '', 'black')
        ls, hatch = COMPENSATION_STYLES[comp[k]]
        t0 = run.t0_ns
        if k == 0 and len(run.demand):
            ax_pose.plot(_time_s(run.demand.stamp_ns, t0), run.demand.pose[:, j] * scale,
                         'k:', label='demanded')
        if len(run.true):
            ax_pose.plot(_time_s(run.true.stamp_ns, t0), run.true.pose[:, j] * scale, color=c,
                         linestyle=ls, label=label)
        stamps, dem, tru = align(run.demand.stamp_ns, run.demand.pose, run.true.stamp_ns,
                                 run.true.pose)
        e = tru[:, j] - dem[:, j]
        if j in ANGULAR_DOFS:
            e = wrap_angle(e)
        ax_err.plot(_time_s(stamps, t0), e * scale, color=c, linestyle=ls, label=label)
        undemanded = [d for d in DOF_NAMES if d in metrics[k]['coupling']]
        peaks = [_scaled(metrics[k]['coupling'][d]['peak_excursion'] or 0.0,
                         DOF_NAMES.index(d) in ANGULAR_DOFS)[0] for d in undemanded]
        ax_coup.bar(np.arange(len(undemanded)) + k * width, peaks, width, color=c,
                    hatch=hatch, edgecolor='white' if hatch else c, label=label)
        ax_coup.set_xticks(np.arange(len(undemanded)) + 0.4 - width / 2,
                           [f'{d} ({"deg" if DOF_NAMES.index(d) in ANGULAR_DOFS else "mm"})'
                            for d in undemanded])
        fb = [metrics[k]['legs'][f'leg_{i + 1}']['feedback_rms_a'] or 0.0
              for i in range(N_LEGS)]
        ax_cur.bar(np.arange(N_LEGS) + k * width, fb, width, color=c, hatch=hatch,
                   edgecolor='white' if hatch else c, label=label)
    ax_cur.set_xticks(np.arange(N_LEGS) + 0.4 - width / 2, [f'leg {i + 1}' for i in range(N_LEGS)])
    ax_cur.set_yscale('log')
    ax_pose.set(xlabel='time (s)', ylabel=f'{main_name} ({unit})', title=f'{main_name} motion')
    ax_err.set(xlabel='time (s)', ylabel=f'{main_name} error ({unit})', title='tracking error')
    ax_coup.set(ylabel='peak excursion (mm or deg)', title='coupled motion, undemanded DOFs')
    ax_cur.set(ylabel='RMS feedback current (A, log)',
               title='feedback current (what the model leaves to the PID)')
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    ax_pose.legend(fontsize=7)           # one legend: colours and styles mean the same in all
    fig.tight_layout()
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# Regression: compare two bags
# --------------------------------------------------------------------------------------------
@dataclass
class FieldDiff:
    """Largest absolute difference of one numeric field over the time-aligned messages."""

    topic: str
    field: str
    max_abs_diff: float
    matched: int
    tolerance: float

    @property
    def passed(self) -> bool:
        """Within tolerance (NaN in the same places counts as equal)."""
        return self.max_abs_diff <= self.tolerance


@dataclass
class CompareReport:
    """Result of :func:`compare_bags`."""

    diffs: list[FieldDiff] = field(default_factory=list)
    only_in_a: list[str] = field(default_factory=list)
    only_in_b: list[str] = field(default_factory=list)
    unmatched: dict[str, tuple[int, int]] = field(default_factory=dict)  # topic: (a, b)
    problems: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """True when every field is within tolerance and nothing is missing."""
        return (not self.problems and not self.only_in_a and not self.only_in_b
                and all(d.passed for d in self.diffs))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {'passed': self.passed, 'only_in_a': self.only_in_a, 'only_in_b': self.only_in_b,
                'problems': self.problems,
                'unmatched': {k: list(v) for k, v in self.unmatched.items()},
                'fields': [{'topic': d.topic, 'field': d.field,
                            'max_abs_diff': _num(d.max_abs_diff) if math.isfinite(d.max_abs_diff)
                            else 'inf', 'matched': d.matched, 'tolerance': d.tolerance,
                            'passed': d.passed} for d in self.diffs]}

    def format(self, only_failures: bool = False) -> str:
        """Text table of the comparison."""
        lines = [f"regression: {'PASS' if self.passed else 'FAIL'}"]
        lines += [f'  only in A: {t}' for t in self.only_in_a]
        lines += [f'  only in B: {t}' for t in self.only_in_b]
        lines += [f'  {p}' for p in self.problems]
        for d in self.diffs:
            if only_failures and d.passed:
                continue
            lines.append(f"  {'ok  ' if d.passed else 'FAIL'} {d.topic} {d.field}: "
                         f'max |diff| {d.max_abs_diff:.3g} (tol {d.tolerance:g}, '
                         f'{d.matched} samples)')
        return '\n'.join(lines)


def _flatten(obj: Any, prefix: str, out: dict[str, Any]) -> None:
    if isinstance(obj, (bool, int, float, np.integer, np.floating, np.bool_)):
        out[prefix] = float(obj)
    elif isinstance(obj, str):
        out[prefix] = obj
    elif isinstance(obj, np.ndarray):
        if obj.dtype.kind in 'biuf':
            for i, v in enumerate(obj.ravel()):
                out[f'{prefix}[{i}]'] = float(v)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _flatten(v, f'{prefix}[{i}]', out)
    elif hasattr(obj, '__dataclass_fields__'):
        for name in obj.__dataclass_fields__:
            if name.startswith('__'):
                continue
            _flatten(getattr(obj, name), f'{prefix}.{name}' if prefix else name, out)


def _message_key(msg: Any, log_time_ns: int) -> int:
    header = getattr(msg, 'header', None)
    if header is not None and hasattr(header, 'stamp'):
        return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    clock = getattr(msg, 'clock', None)
    if clock is not None and hasattr(clock, 'nanosec'):
        return int(clock.sec) * 1_000_000_000 + int(clock.nanosec)
    return int(log_time_ns)


def _topic_table(bag: str | os.PathLike[str], topics: Iterable[str] | None
                 ) -> dict[str, dict[int, dict[str, Any]]]:
    table: dict[str, dict[int, dict[str, Any]]] = {}
    for m in read_messages(bag, list(topics) if topics is not None else None):
        flat: dict[str, Any] = {}
        _flatten(m.msg, '', flat)
        table.setdefault(m.topic, {})[_message_key(m.msg, m.log_time_ns)] = flat  # last wins
    return table


def _tolerance_for(topic: str, name: str, default: float,
                   overrides: Mapping[str, float]) -> float:
    for key in (f'{topic}/{name}', f'{topic}/{name.split("[")[0]}', topic):
        if key in overrides:
            return overrides[key]
    return default


def compare_bags(bag_a: str | os.PathLike[str], bag_b: str | os.PathLike[str], *,
                 tolerance: float = 1e-9, field_tolerances: Mapping[str, float] | None = None,
                 topics: Sequence[str] | None = None,
                 max_unmatched_fraction: float = 0.05) -> CompareReport:
    """Compare every numeric field of every topic of two bags, time-aligned by header stamp.

    Messages are keyed by ``header.stamp`` (``Clock.clock``; log time for unstamped types);
    for a repeated stamp the last message counts. For each field, the largest absolute
    difference over the stamps both bags hold is checked against the tolerance (an override
    ``'/topic/field'``, ``'/topic/array_field'`` or ``'/topic'`` in ``field_tolerances``, else
    ``tolerance``). String fields count as a difference of ``inf`` when they differ anywhere.

    The comparison fails also when a topic is in one bag only, when a topic has no common
    stamp, or when more than ``max_unmatched_fraction`` of either bag's stamps are unmatched.
    """
    overrides = dict(field_tolerances or {})
    a, b = _topic_table(bag_a, topics), _topic_table(bag_b, topics)
    report = CompareReport(only_in_a=sorted(set(a) - set(b)), only_in_b=sorted(set(b) - set(a)))
    for topic in sorted(set(a) & set(b)):
        ta, tb = a[topic], b[topic]
        common = sorted(set(ta) & set(tb))
        ua, ub = len(ta) - len(common), len(tb) - len(common)
        if ua or ub:
            report.unmatched[topic] = (ua, ub)
        if not common:
            report.problems.append(f'{topic}: no common stamps ({len(ta)} vs {len(tb)} messages)')
            continue
        if ua > max_unmatched_fraction * len(ta) or ub > max_unmatched_fraction * len(tb):
            report.problems.append(f'{topic}: {ua} stamps only in A, {ub} only in B')
        names = sorted(set().union(*(ta[k].keys() for k in common)) |
                       set().union(*(tb[k].keys() for k in common)))
        for name in names:
            va = [ta[k].get(name) for k in common]
            vb = [tb[k].get(name) for k in common]
            if any(isinstance(v, str) for v in va + vb):
                diff = 0.0 if va == vb else math.inf
            elif any(v is None for v in va + vb):
                diff = math.inf  # the field exists in one bag only (different array sizes)
            else:
                xa, xb = np.array(va, float), np.array(vb, float)
                same_nan = np.isnan(xa) & np.isnan(xb)
                d = np.where(same_nan, 0.0, np.abs(xa - xb))
                diff = float(np.max(np.where(np.isnan(d), np.inf, d)))
            report.diffs.append(FieldDiff(topic, name, diff, len(common),
                                          _tolerance_for(topic, name, tolerance, overrides)))
    return report


# --------------------------------------------------------------------------------------------
# One call for the orchestrator
# --------------------------------------------------------------------------------------------
def write_report(bag: str | os.PathLike[str], out_dir: str | os.PathLike[str], *,
                 neutral_height_m: float | None = None, figures: bool = True) -> dict[str, Any]:
    """Analyse a bag into ``out_dir``: ``metrics.json``, ``metrics.csv`` and the figures.

    Returns the metrics dict (with ``figures``: the PNG paths written).
    """
    out = Path(out_dir)
    run = load_run(bag, neutral_height_m)
    metrics = compute_metrics(run)
    metrics['figures'] = [str(p) for p in write_figures(run, out)] if figures else []
    write_json(metrics, out / 'metrics.json')
    write_csv(metrics, out / 'metrics.csv')
    return metrics


def _parse_field_tolerances(entries: Sequence[str]) -> dict[str, float]:
    out = {}
    for entry in entries:
        key, sep, value = entry.rpartition('=')
        if not sep or not key:
            raise ValueError(f"--field-tolerance: expected '/topic/field=TOL', got {entry!r}")
        out[key] = float(value)
    return out


def main(argv: list[str] | None = None) -> int:
    """``analyse`` command: metrics table, JSON/CSV, figures, optional regression comparison.

    Exit status: 0 on success, 1 when ``--compare`` finds a difference, 2 on an error.
    """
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
    parser.add_argument('--neutral-height-m', type=float, default=None,
                        help='neutral height z_p0 (m); default from the bag or the model')
    parser.add_argument('--threshold-m', type=float, default=DEFAULT_THRESHOLD_M,
                        help='peak-to-peak above which a linear DOF counts as demanded (m)')
    parser.add_argument('--threshold-deg', type=float, default=math.degrees(DEFAULT_THRESHOLD_RAD),
                        help='peak-to-peak above which an angular DOF counts as demanded (deg)')
    parser.add_argument('--quiet', action='store_true', help='no table on stdout')
    args = parser.parse_args(argv)
    from stewart_sim.bag_io import ensure_readable

    try:
        # A killed recorder's bag (no metadata.yaml) is recovered first, with a notice.
        ensure_readable(args.bag, notice=lambda text: print(text, file=sys.stderr))
        if args.compare:
            ensure_readable(args.compare, notice=lambda text: print(text, file=sys.stderr))
        run = load_run(args.bag, args.neutral_height_m)
        metrics = compute_metrics(run, threshold_m=args.threshold_m,
                                  threshold_rad=math.radians(args.threshold_deg))
        if args.figures:
            metrics['figures'] = [str(p) for p in write_figures(run, args.figures)]
        if args.json:
            write_json(metrics, args.json)
        if args.csv:
            write_csv(metrics, args.csv)
        if not args.quiet:
            print(format_table(metrics))
        if args.compare:
            report = compare_bags(args.bag, args.compare, tolerance=args.tolerance,
                                  field_tolerances=_parse_field_tolerances(args.field_tolerance))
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
