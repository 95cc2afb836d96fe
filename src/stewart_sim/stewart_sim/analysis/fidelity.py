"""Motion fidelity of a ``playback`` or ``washout`` run: what the payload felt against the record.

From the run's bag (true pose and twist of the platform, leg state, currents) and its
``run.yaml`` (which motion spec it played), at the payload point (the spec's
``payload_offset_m`` from ``p``, platform axes):

* reproduced cues: specific force ``f = R^T (a - g_w)`` (gravity included, payload frame) and
  angular velocity ``R^T omega`` (:mod:`stewart_sim.motion.cues`) from the true motion; the
  world acceleration is the central difference of the recorded twist, low-passed (zero-phase
  4th-order Butterworth, 20 Hz) because the twist is sampled, not the acceleration;
* reference cues: the record's own (tapered, unscaled; :class:`PreparedMotion`), at profile time
  ``t - start_delay_s``; the demanded cues (the profile's) separate the washout/scaling loss from
  the servo's tracking error;
* per axis (``f_x, f_y, f_z, p, q, r``): RMS error against the record and against the demand,
  correlation with the record, and at the record's dominant frequency (Welch PSD peak) the
  coherence and the phase lag (cross-spectral density, ``scipy.signal.csd``);
* limit utilisation: stroke (excursion from the neutral length over the room to the nearer
  end), leg speed, current (peak over the actuator's limit), and the fit's scale and binding
  limit;
* for a ``washout`` run, the perceived cues (:mod:`stewart_sim.motion.vestibular`: otolith and
  semicircular-canal models, unit DC gain, the same model for both): the payload's perceived
  specific force and angular velocity against the record's, per axis RMS error and
  correlation (``perceived``), and the figure ``fidelity_perceived.png``.
"""
from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, coherence, csd, sosfiltfilt, welch

from stewart_model import (build_platform, default_params_path, load_params,
                           pose_derivatives_to_twist_accel)
from stewart_sim.analysis.load import RunData, run_parameters
from stewart_sim.motion.cues import angular_velocity_payload, specific_force_payload
from stewart_sim.motion.prepare import MOTION_PROFILES, PreparedMotion, prepare_motion
from stewart_sim.motion.vestibular import VestibularModel, perceived
from stewart_sim.trajectory.profiles import (DEFAULT_ACCELERATION_LIMITS,
                                             DEFAULT_VELOCITY_LIMITS)

__all__ = ['AXES', 'fidelity_metrics', 'axis_metrics', 'perceived_metrics', 'fidelity_rows',
           'fidelity_table', 'write_fidelity_figures']

Array = NDArray[np.float64]
AXES = ('f_x', 'f_y', 'f_z', 'p', 'q', 'r')
UNITS = ('m/s^2',) * 3 + ('rad/s',) * 3
_ACCEL_CUTOFF_HZ = 20.0


def _prepared(trajectory: Mapping[str, Any]) -> PreparedMotion:
    from stewart_sim.engines.scenario import resolve_portable_path  # package:// as the node

    platform = build_platform(load_params(trajectory.get('params_file') or default_params_path()))
    return prepare_motion(str(trajectory['profile']),
                          resolve_portable_path(str(trajectory['motion_file'])), platform,
                          tuple(trajectory.get('velocity_limits', DEFAULT_VELOCITY_LIMITS)),
                          tuple(trajectory.get('acceleration_limits',
                                               DEFAULT_ACCELERATION_LIMITS)))


def axis_metrics(reference: Array, reproduced: Array, demanded: Array,
                 rate_hz: float) -> Dict[str, Optional[float]]:
    """RMS errors, correlation and, at the reference's PSD peak, coherence and phase lag.

    Parameters
    ----------
    reference, reproduced, demanded : ndarray (N,)
        One axis of the record's, the true and the demanded cue, on one uniform grid.
    rate_hz : float
        Grid rate [Hz].
    """
    nper = int(min(reference.shape[0], max(256, 2 ** int(math.log2(20.0 * rate_hz)))))
    f, p_ref = welch(reference, fs=rate_hz, nperseg=nper)
    k = int(np.argmax(p_ref[1:]) + 1)
    _, pxy = csd(reference, reproduced, fs=rate_hz, nperseg=nper)
    _, coh = coherence(reference, reproduced, fs=rate_hz, nperseg=nper)
    lag_rad = -float(np.angle(pxy[k]))
    flat = float(np.std(reference)) < 1e-9 or float(np.std(reproduced)) < 1e-9
    return {
        'rms_error': float(np.sqrt(np.mean((reproduced - reference) ** 2))),
        'rms_error_vs_demand': float(np.sqrt(np.mean((reproduced - demanded) ** 2))),
        'rms_reference': float(np.sqrt(np.mean(reference ** 2))),
        'correlation': None if flat else float(np.corrcoef(reference, reproduced)[0, 1]),
        'peak_frequency_hz': float(f[k]),
        'coherence_at_peak': None if flat else float(coh[k]),
        'phase_lag_deg': None if flat else math.degrees(lag_rad),
        'delay_ms': None if flat else 1e3 * lag_rad / (2.0 * math.pi * float(f[k])),
    }


def perceived_metrics(reference: Array, reproduced: Array, rate_hz: float,
                      model: VestibularModel = VestibularModel()
                      ) -> tuple[Dict[str, Any], Array, Array]:
    """Return the perceived cues of the record and of the payload, through one vestibular model.

    Parameters
    ----------
    reference, reproduced : ndarray (N, 6)
        ``f_x, f_y, f_z`` [m/s^2] and ``p, q, r`` [rad/s] of the record and of the payload, on
        one uniform grid that starts at rest (the model starts adapted to the first sample).
    rate_hz : float
        Grid rate [Hz].
    model : VestibularModel
        The otolith and canal parameters (the defaults: Telban & Cardullo, unit DC gain).

    Returns
    -------
    metrics : dict
        ``{'model': parameters, 'axes': {axis: {unit, rms_reference, rms_error,
        correlation}}}``, the perceived record's RMS and the RMS error and correlation of the
        perceived payload against it.
    perceived_reference, perceived_reproduced : ndarray (N, 6)
    """
    dt_s = 1.0 / rate_hz
    ref_p = np.hstack(perceived(reference[:, :3], reference[:, 3:], dt_s, model))
    rep_p = np.hstack(perceived(reproduced[:, :3], reproduced[:, 3:], dt_s, model))
    axes: Dict[str, Dict[str, Any]] = {}
    for j, (axis, unit) in enumerate(zip(AXES, UNITS)):
        flat = float(np.std(ref_p[:, j])) < 1e-9 or float(np.std(rep_p[:, j])) < 1e-9
        axes[axis] = {
            'unit': unit,
            'rms_reference': float(np.sqrt(np.mean(ref_p[:, j] ** 2))),
            'rms_error': float(np.sqrt(np.mean((rep_p[:, j] - ref_p[:, j]) ** 2))),
            'correlation': None if flat else float(np.corrcoef(ref_p[:, j], rep_p[:, j])[0, 1]),
        }
    return {'model': asdict(model), 'axes': axes}, ref_p, rep_p


def _reproduced(run: RunData, offset_m: Array, rate_hz: float) -> tuple[Array, Array]:
    pose, twist = run.true.pose, run.true.twist
    accel = np.gradient(twist, 1.0 / rate_hz, axis=0)
    if accel.shape[0] > 30:
        accel = sosfiltfilt(butter(4, _ACCEL_CUTOFF_HZ, fs=rate_hz, output='sos'), accel, axis=0)
    return (specific_force_payload(pose, twist, accel, offset_m),
            angular_velocity_payload(pose, twist))


def _utilisation(run: RunData, prepared: PreparedMotion, platform_file: str) -> Dict[str, Any]:
    platform = build_platform(load_params(platform_file or default_params_path()))
    l0 = np.asarray(platform.neutral_lengths_m)
    lim = dict(prepared.spec.limits)
    margin = float(lim.get('stroke_margin_m', 0.02))
    room = np.where(run.legs.length_m >= l0, platform.max_length_m - margin - l0,
                    l0 - platform.min_length_m - margin)
    return {
        'scale': prepared.fit.scale, 'binding_limit': prepared.fit.binding,
        'stroke': float(np.max(np.abs(run.legs.length_m - l0) / room)),
        'leg_speed': float(np.abs(run.legs.velocity_m_s).max()
                           / float(lim.get('leg_speed_limit_m_s', 0.5))),
        'current': float(np.abs(run.currents.total_a).max()
                         / float(platform.actuator.current_limit_a)),
    }


def fidelity_metrics(run: RunData) -> Optional[Dict[str, Any]]:
    """Return the fidelity of a motion run (module docstring), or None for other profiles."""
    params = run_parameters(run.path)
    trajectory = dict((params or {}).get('trajectory') or {})
    if trajectory.get('profile') not in MOTION_PROFILES or len(run.true) < 64:
        return None
    prepared = _prepared(trajectory)
    stamps = run.true.stamp_ns
    rate_hz = 1e9 / float(np.median(np.diff(stamps)))
    tau = (stamps - run.demand.stamp_ns[0]) * 1e-9 - float(trajectory.get('start_delay_s', 0.5))
    inside = (tau >= 0.0) & (tau <= prepared.motion.duration_s)
    offset = np.asarray(prepared.spec.payload_offset_m, float)
    f_rep, w_rep = _reproduced(run, offset, rate_hz)
    ref = np.hstack([np.stack([np.interp(tau, prepared.time_s, c[:, j]) for j in range(3)], 1)
                     for c in (prepared.reference_force_m_s2, prepared.reference_rate_rad_s)])
    pose, rate, acc = prepared.motion.pose_derivatives(np.clip(tau, 0.0, None))
    twist, accel = pose_derivatives_to_twist_accel(pose, rate, acc)
    dem = np.hstack([specific_force_payload(pose, twist, accel, offset),
                     angular_velocity_payload(pose, twist)])
    rep = np.hstack([f_rep, w_rep])
    axes = {a: {'unit': u, **axis_metrics(ref[inside, j], rep[inside, j], dem[inside, j],
                                          rate_hz)}
            for j, (a, u) in enumerate(zip(AXES, UNITS))}
    series = {'t_s': tau[inside], 'reference': ref[inside], 'reproduced': rep[inside],
              'demanded': dem[inside], 'rate_hz': rate_hz, 'run': str(run.path)}
    out = {'mode': prepared.mode, 'motion_file': str(trajectory['motion_file']),
           'payload_offset_m': offset.tolist(), 'axes': axes,
           'utilisation': _utilisation(run, prepared, str(trajectory.get('params_file', ''))),
           '_series': series}
    if prepared.mode == 'washout':      # perceived motion: the washout case (issue #26)
        out['perceived'], series['perceived_reference'], series['perceived_reproduced'] = \
            perceived_metrics(series['reference'], series['reproduced'], rate_hz)
    return out


def fidelity_rows(fidelity: Mapping[str, Any]) -> List[tuple[str, str, str, Any, str]]:
    """``(section, item, metric, value, unit)`` rows of the metrics CSV."""
    rows: List[tuple[str, str, str, Any, str]] = []
    for axis, e in fidelity['axes'].items():
        for key in ('rms_error', 'rms_error_vs_demand', 'rms_reference'):
            rows.append(('fidelity', axis, key, e[key], e['unit']))
        rows += [('fidelity', axis, 'correlation', e['correlation'], '1'),
                 ('fidelity', axis, 'coherence_at_peak', e['coherence_at_peak'], '1'),
                 ('fidelity', axis, 'phase_lag_deg', e['phase_lag_deg'], 'deg'),
                 ('fidelity', axis, 'delay_ms', e['delay_ms'], 'ms')]
    for key, value in fidelity['utilisation'].items():
        rows.append(('fidelity', 'limits', key, value, '' if key == 'binding_limit' else '1'))
    for axis, e in (fidelity.get('perceived') or {}).get('axes', {}).items():
        rows += [('fidelity_perceived', axis, 'rms_reference', e['rms_reference'], e['unit']),
                 ('fidelity_perceived', axis, 'rms_error', e['rms_error'], e['unit']),
                 ('fidelity_perceived', axis, 'correlation', e['correlation'], '1')]
    return rows


def _f(v: Any) -> str:
    return '-' if v is None else f'{v:.3g}' if isinstance(v, float) else str(v)


def fidelity_table(fidelity: Mapping[str, Any]) -> List[str]:
    """Lines of the metrics table's fidelity section."""
    u = fidelity['utilisation']
    lines = [f"motion fidelity ({fidelity['mode']}, payload point {fidelity['payload_offset_m']}"
             f" m): scale {_f(u['scale'])}, binding limit {u['binding_limit']}; utilisation "
             f"stroke {100 * u['stroke']:.0f}%, leg speed {100 * u['leg_speed']:.0f}%, current "
             f"{100 * u['current']:.0f}%",
             f"{'axis':5} {'unit':6} {'RMS ref':>8} {'RMS err':>8} {'err vs dem':>10} "
             f"{'corr':>6} {'f_peak Hz':>9} {'coh':>5} {'lag deg':>8}"]
    for axis, e in fidelity['axes'].items():
        lines.append(f"{axis:5} {e['unit']:6} {_f(e['rms_reference']):>8} "
                     f"{_f(e['rms_error']):>8} {_f(e['rms_error_vs_demand']):>10} "
                     f"{_f(e['correlation']):>6} {_f(e['peak_frequency_hz']):>9} "
                     f"{_f(e['coherence_at_peak']):>5} {_f(e['phase_lag_deg']):>8}")
    if fidelity.get('perceived'):
        lines += ['', 'perceived (otolith and canal models, unit DC gain; the record and the '
                      'payload through the same model):',
                  f"{'axis':5} {'unit':6} {'RMS ref':>8} {'RMS err':>8} {'corr':>6}"]
        for axis, e in fidelity['perceived']['axes'].items():
            lines.append(f"{axis:5} {e['unit']:6} {_f(e['rms_reference']):>8} "
                         f"{_f(e['rms_error']):>8} {_f(e['correlation']):>6}")
    return lines


def write_fidelity_figures(fidelity: Mapping[str, Any], out_dir: Path) -> List[Path]:
    """Overlay (record, demand, reproduced) and PSD figures; returns the PNG paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    s = fidelity['_series']
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / 'fidelity_overlay.png', out_dir / 'fidelity_psd.png']
    fig, axs = plt.subplots(6, 1, figsize=(10, 12), sharex=True)
    for j, ax in enumerate(axs):
        ax.plot(s['t_s'], s['reference'][:, j], label='record', lw=1.2)
        ax.plot(s['t_s'], s['demanded'][:, j], label='demand (after fit)', lw=0.9, ls='--')
        ax.plot(s['t_s'], s['reproduced'][:, j], label='payload (true)', lw=0.9)
        ax.set_ylabel(f'{AXES[j]} [{UNITS[j]}]')
    axs[0].legend(loc='upper right', fontsize=8)
    axs[-1].set_xlabel('motion time [s]')
    fig.suptitle(f"payload cues, {fidelity['mode']}: {fidelity['motion_file']}")
    fig.tight_layout()
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    fig, axs = plt.subplots(2, 3, figsize=(12, 6))
    nper = int(min(s['t_s'].shape[0], 2 ** int(math.log2(20.0 * s['rate_hz']))))
    for j, ax in enumerate(axs.ravel()):
        for key, label in (('reference', 'record'), ('reproduced', 'payload')):
            f, p = welch(s[key][:, j], fs=s['rate_hz'], nperseg=nper)
            ax.semilogy(f[1:], p[1:] + 1e-16, label=label)
        ax.set_xlim(0.0, 5.0)
        ax.set_title(AXES[j])
        ax.set_xlabel('Hz')
    axs[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    if 'perceived_reference' in s:
        paths.append(_perceived_figure(fidelity, out_dir / 'fidelity_perceived.png'))
    return paths


def _perceived_figure(fidelity: Mapping[str, Any], path: Path) -> Path:
    import matplotlib.pyplot as plt

    s = fidelity['_series']
    fig, axs = plt.subplots(6, 1, figsize=(10, 12), sharex=True)
    for j, ax in enumerate(axs):
        ax.plot(s['t_s'], s['reference'][:, j], label='record', lw=0.8, color='0.7')
        ax.plot(s['t_s'], s['perceived_reference'][:, j], label='record, perceived', lw=1.2)
        ax.plot(s['t_s'], s['perceived_reproduced'][:, j], label='payload, perceived', lw=0.9)
        ax.set_ylabel(f'{AXES[j]} [{UNITS[j]}]')
    axs[0].legend(loc='upper right', fontsize=8)
    axs[-1].set_xlabel('motion time [s]')
    fig.suptitle(f"perceived cues (otolith / canal models), {fidelity['mode']} run: "
                 f"{s['run']}\nmotion: {fidelity['motion_file']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
