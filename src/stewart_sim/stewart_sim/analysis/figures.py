"""Figures of a run (the paper's Figures 3a-d / 4a-d layout) and of several runs compared.

PNG files through matplotlib's Agg backend (imported on first use, so the metrics need no
matplotlib); the quantities are those of :mod:`.metrics`.
"""
from __future__ import annotations

import math
import os
import signal
import sys
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from stewart_model.feedforward import FEEDFORWARD_MODELS
from stewart_model.rotations import wrap_angle
from stewart_sim.analysis.load import (ANGULAR_DOFS, DOF_NAMES, LINEAR_DOFS, N_LEGS, RunData,
                                       load_run)
from stewart_sim.analysis.metrics import _scaled, align, compute_metrics

__all__ = ['write_figures', 'compare_figure', 'run_caption', 'moving_rms', 'near_zero_label',
           'MODEL_COLORS', 'COMPENSATION_STYLES', 'NEAR_ZERO_MOTION', 'NEAR_ZERO_ERROR',
           'FEEDBACK_RMS_WINDOW_S']

Array = NDArray[np.float64]


def _plt() -> Any:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


_COLORS = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red', 'tab:purple', 'tab:brown')


def _time_s(stamps: NDArray[np.int64], t0: int) -> Array:
    return ((stamps - t0) * 1e-9).astype(np.float64, copy=False)    # float64 already: no copy


#: Below this largest |value| (in the panel's display unit, mm, deg, mm/s, deg/s) a panel of
#: motion shows numerical noise, not motion: it is drawn on a fixed axis of ± this and labelled
#: with its maximum, instead of autoscaling 1e-7 deg into what looks like an oscillation.
NEAR_ZERO_MOTION = 1e-2
#: The same for the tracking-error panels (an error of 1e-4 mm or deg is far below anything
#: the controller or a sensor resolves).
NEAR_ZERO_ERROR = 1e-4
#: Window of the moving RMS of the feedback currents (s): 50 control steps at 1 kHz, short
#: against the 1-4 s of a manoeuvre, long enough to turn the 1 kHz jitter into a level.
FEEDBACK_RMS_WINDOW_S = 0.05


def _file_name(path: str) -> str:
    """Return the file name of a provenance path (``package://pkg/config/x.yaml``: x.yaml)."""
    return path.rstrip('/').rsplit('/', 1)[-1] if path else '?'


def run_caption(run: RunData, *, settings: bool = True) -> tuple[str, str]:
    """Return the scenario and a one-line subtitle of a run, from the bag's own metadata.

    The subtitle names the feedforward model and coupling compensation (unless ``settings``
    is False: a comparison across them), the plant's and the controller's platform files,
    the engine and the date the bag was written (``custom_data`` of its ``metadata.yaml`` and
    that file's time); keys a bag lacks read ``?``.
    """
    import datetime

    from stewart_sim.bags import bag_custom_data

    meta = bag_custom_data(run.path)
    comp = {'true': 'on', 'false': 'off'}.get(meta.get('stewart/coupling_compensation', ''), '?')
    plant = _file_name(meta.get('stewart/plant_params', ''))
    ctrl = _file_name(meta.get('stewart/controller_params', ''))
    same = meta.get('stewart/plant_params_sha256') == meta.get('stewart/controller_params_sha256')
    files = f'platform {plant} (plant = controller)' if same and plant == ctrl else (
        f'plant {plant}, controller {ctrl}')
    try:
        mtime = (Path(run.path) / 'metadata.yaml').stat().st_mtime
        date = datetime.datetime.fromtimestamp(mtime, datetime.timezone.utc).strftime('%Y-%m-%d')
    except OSError:
        date = '?'
    subtitle = (f"feedforward {meta.get('stewart/feedforward_model', '?')}, compensation "
                f'{comp}; ' if settings else '') + (
        f"{files}; engine {meta.get('stewart/engine', '?')}; recorded {date}")
    return meta.get('stewart/scenario', run.path.name), subtitle


def _titled(fig: Any, run: RunData, what: str) -> None:
    """Title (what, scenario) and subtitle (the run's settings) of a run's figure."""
    scenario, subtitle = run_caption(run)
    fig.suptitle(f'{what} — {scenario}\n{subtitle}', fontsize=9)


#: The four figures of a run: file name and builder (``builder(plt, run)`` -> figure).
_RUN_FIGURES: tuple[tuple[str, Callable[[Any, RunData], Any]], ...] = (
    ('fig_a_pose.png', lambda plt, run: _motion_figure(plt, run, 'pose', ('mm', 'deg'), 'Pose')),
    ('fig_b_velocity.png', lambda plt, run: _motion_figure(plt, run, 'twist', ('mm/s', 'deg/s'),
                                                           'Velocity')),
    ('fig_c_leg_forces.png', lambda plt, run: _leg_force_figure(plt, run)),
    ('fig_d_currents.png', lambda plt, run: _currents_figure(plt, run)),
)

#: How long a figure process may take before this one draws its figures itself (s).
FIGURE_CHILD_TIMEOUT_S = 120.0


def write_figures(run: RunData, out_dir: str | os.PathLike[str], *, dpi: int = 120,
                  prefix: str = '', processes: int = 1) -> list[Path]:
    """Write the four figures of a run as PNG, in the layout of the paper's Figures 3/4.

    (a) pose of the platform centre vs time (translations mm, rotations deg; demand dotted),
    each with its tracking error (true - demanded) below, (b) the same for the velocities
    (mm/s, deg/s), (c) leg forces (N), (d) currents: total, feedforward and the feedback as
    its RMS over :data:`FEEDBACK_RMS_WINDOW_S` (A). Titled from the bag's metadata
    (:func:`run_caption`); near-zero panels on a fixed axis, labelled with their maximum.

    ``processes=2`` draws (b) and (c) in a forked child process while this one draws (a) and
    (d) (POSIX only; matplotlib's import and the drawing are single-threaded Python, so on
    two free cores this takes about half the time). The files are the same either way: a
    figure the child did not write (it failed, or took over :data:`FIGURE_CHILD_TIMEOUT_S`)
    is drawn here afterwards.

    Returns
    -------
    list of Path
        ``fig_a_pose.png``, ``fig_b_velocity.png``, ``fig_c_leg_forces.png``,
        ``fig_d_currents.png`` in ``out_dir``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f'{prefix}{name}' for name, _ in _RUN_FIGURES]
    jobs = list(zip(paths, (build for _, build in _RUN_FIGURES)))
    # (b) and (c) there, (a) and (d) here: about 0.9 and 1.0 s of drawing each.
    theirs = jobs[1:3] if processes > 1 and hasattr(os, 'fork') else []
    ours = [job for job in jobs if job not in theirs]
    child = _draw_in_child(run, theirs, dpi) if theirs else None
    _draw(run, ours, dpi)
    if child is not None and not _child_succeeded(child, FIGURE_CHILD_TIMEOUT_S):
        _draw(run, theirs, dpi)
    return paths


def _draw(run: RunData, jobs: Sequence[tuple[Path, Callable[[Any, RunData], Any]]],
          dpi: int) -> None:
    """Draw and save each ``(path, builder)`` of ``jobs``."""
    plt = _plt()
    for path, build in jobs:
        _save(plt, build(plt, run), path, dpi)


def _draw_in_child(run: RunData, jobs: Sequence[tuple[Path, Callable[[Any, RunData], Any]]],
                   dpi: int) -> int | None:
    """Fork a process that draws ``jobs`` and exits (0: all written); its pid, or None."""
    try:
        pid = os.fork()
    except OSError:
        return None                      # no process to spare: this one draws them all
    if pid:
        return pid
    code = 1
    try:
        _draw(run, jobs, dpi)
        code = 0
    except KeyboardInterrupt:
        code = 130                       # Ctrl-C reached the whole group: the parent says so
    except BaseException:  # noqa: BLE001 - the parent draws them instead; say why here
        traceback.print_exc()
        sys.stderr.flush()
    finally:
        os._exit(code)                   # never return into the parent's stack


def _child_succeeded(pid: int, timeout_s: float) -> bool:
    """Wait (at most ``timeout_s``) for the figure process ``pid``; True if it exited 0."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status) == 0
        time.sleep(0.01)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    return False


def _save(plt: Any, fig: Any, path: Path, dpi: int) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def near_zero_label(values: Array, floor: float, what: str, unit: str) -> str | None:
    """Return the label of a panel whose largest |value| is below ``floor``, else None.

    ``values`` in the display unit; e.g. ``'coupled rotation, max 3.1e-07 deg (axis fixed
    at ±0.01 deg)'``.
    """
    finite = np.abs(values[np.isfinite(values)]) if np.size(values) else np.zeros(0)
    peak = float(finite.max()) if finite.size else 0.0
    if peak >= floor:
        return None
    return f'{what}, max {peak:.2g} {unit} (axis fixed at ±{floor:g} {unit})'


def _mark_near_zero(ax: Any, values: Array, floor: float, what: str, unit: str) -> None:
    """Fix the axis of a near-zero panel to ± ``floor`` and say so in the panel."""
    label = near_zero_label(values, floor, what, unit)
    if label is not None:
        ax.set_ylim(-floor, floor)
        ax.text(0.01, 0.05, label, transform=ax.transAxes, ha='left', va='bottom',
                fontsize=8, bbox={'facecolor': 'white', 'alpha': 0.85, 'edgecolor': '0.7'})


def _motion_error(run: RunData, series_attr: str) -> tuple[NDArray[np.int64], Array]:
    """Stamps and true - demanded of ``pose`` or ``twist`` (angles wrapped), aligned."""
    stamps, dem, tru = align(run.demand.stamp_ns, getattr(run.demand, series_attr),
                             run.true.stamp_ns, getattr(run.true, series_attr))
    err = tru - dem
    if series_attr == 'pose' and len(err):
        err[:, list(ANGULAR_DOFS)] = wrap_angle(err[:, list(ANGULAR_DOFS)])
    return stamps, err


def _motion_figure(plt: Any, run: RunData, series_attr: str, units: tuple[str, str],
                   label: str) -> Any:
    """Figure (a) or (b): translations, their error, rotations, their error; demand dotted."""
    t0 = run.t0_ns
    td, tt = _time_s(run.demand.stamp_ns, t0), _time_s(run.true.stamp_ns, t0)
    stamps_e, err = _motion_error(run, series_attr)
    te = _time_s(stamps_e, t0)
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True,
                             gridspec_kw={'height_ratios': [3, 1.6, 3, 1.6]})
    for row, (dofs, unit, scale) in enumerate(((LINEAR_DOFS, units[0], 1e3),
                                               (ANGULAR_DOFS, units[1], math.degrees(1.0)))):
        ax, ax_err = axes[2 * row], axes[2 * row + 1]
        for j in dofs:
            sym = DOF_NAMES[j] if series_attr == 'pose' else f'd{DOF_NAMES[j]}/dt'
            if len(tt):
                ax.plot(tt, getattr(run.true, series_attr)[:, j] * scale, color=_COLORS[j],
                        label=f'{sym} true')
            if len(td):
                ax.plot(td, getattr(run.demand, series_attr)[:, j] * scale, color=_COLORS[j],
                        linestyle=':', label=f'{sym} demanded')
            if len(te):
                ax_err.plot(te, err[:, j] * scale, color=_COLORS[j], label=sym)
        kind = ('translation', 'rotation')[row] if series_attr == 'pose' else (
            'linear velocity', 'angular velocity')[row]
        shown = np.concatenate([getattr(s, series_attr)[:, list(dofs)].ravel() * scale
                                for s in (run.true, run.demand)])
        demanded = np.abs(run.demand.pose[:, list(dofs)]).max(initial=0.0) > 1e-9
        _mark_near_zero(ax, shown, NEAR_ZERO_MOTION,
                        f'{"coupled " if not demanded else ""}{kind}', unit)
        _mark_near_zero(ax_err, err[:, list(dofs)].ravel() * scale if len(err) else
                        np.zeros(0), NEAR_ZERO_ERROR, f'{kind} error', unit)
        ax.set_ylabel(f'{kind} ({unit})')
        ax_err.set_ylabel(f'error ({unit})')
        ax.legend(fontsize=7, ncol=3, loc='upper right')
        ax_err.legend(fontsize=7, ncol=3, loc='upper right')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel('time (s)')
    _titled(fig, run, f'{label} of the platform centre (error = true − demanded)')
    return fig


def _leg_force_figure(plt: Any, run: RunData) -> Any:
    """Figure (c): the leg forces."""
    fig, ax = plt.subplots(figsize=(8, 4.4))
    tl = _time_s(run.legs.stamp_ns, run.t0_ns)
    for i in range(N_LEGS):
        if len(tl):
            ax.plot(tl, run.legs.force_n[:, i], color=_COLORS[i], label=f'leg {i + 1}')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('leg force (N)')
    _titled(fig, run, 'Leg forces')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=3, loc='lower right')
    return fig


def moving_rms(t_s: Array, x: Array, window_s: float) -> Array:
    """RMS of ``x`` over the trailing ``window_s`` at each sample (columns independently).

    ``t_s`` (N,) increasing; ``x`` (N,) or (N, k). At the start the window holds the samples
    there are. Exact (cumulative sums of squares), O(N).
    """
    x2 = np.asarray(x, dtype=np.float64) ** 2
    csum = np.concatenate([np.zeros((1, *x2.shape[1:])), np.cumsum(x2, axis=0)])
    start = np.searchsorted(t_s, t_s - window_s, side='right')
    n = (np.arange(1, len(t_s) + 1) - start).reshape(-1, *([1] * (x2.ndim - 1)))
    mean = (csum[1:] - csum[start]) / np.maximum(n, 1)
    return np.sqrt(np.maximum(mean, 0.0))       # rounding can leave -1e-20


def _currents_figure(plt: Any, run: RunData) -> Any:
    """Figure (d): total and feedforward currents per leg, and the feedback's moving RMS."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8.4), sharex=True)
    tc = _time_s(run.currents.stamp_ns, run.t0_ns)
    ms = 1e3 * FEEDBACK_RMS_WINDOW_S
    fb_rms = moving_rms(tc, run.currents.feedback_a, FEEDBACK_RMS_WINDOW_S)
    for ax, values, what in zip(axes, (run.currents.total_a, run.currents.feedforward_a, fb_rms),
                                ('total current (A)', 'feedforward current (A)',
                                 f'feedback current,\nRMS over {ms:.0f} ms (A)')):
        for i in range(N_LEGS):
            if len(tc):
                ax.plot(tc, values[:, i], color=_COLORS[i], label=f'leg {i + 1}')
        ax.set_ylabel(what)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=6, loc='upper right')
    if len(tc) and np.ptp(run.currents.total_a, axis=1).max() < 1e-3 * max(
            float(np.ptp(run.currents.total_a)), 1e-12):
        # a symmetric motion: six identical curves show as one, say so instead of hiding it
        axes[0].text(0.01, 0.04, 'all six legs coincide to 0.1 % of the range (symmetric '
                     'motion)', fontsize=8, transform=axes[0].transAxes)
    _titled(fig, run, 'Motor currents')
    axes[-1].set_xlabel('time (s)')
    return fig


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


def _compare_one(axes: Sequence[Any], k: int, run: RunData, label: str,
                 metrics: dict[str, Any], j: int, scale: float, compensated: bool,
                 width: float) -> None:
    """Draw run ``k`` of a comparison into the four panels (its colour, style, bar slot)."""
    ax_pose, ax_err, ax_coup, ax_cur = axes
    c = MODEL_COLORS.get(_run_model(run) or '', 'black')
    ls, hatch = COMPENSATION_STYLES[compensated]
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
    undemanded = [d for d in DOF_NAMES if d in metrics['coupling']]
    peaks = [_scaled(metrics['coupling'][d]['peak_excursion'] or 0.0,
                     DOF_NAMES.index(d) in ANGULAR_DOFS)[0] for d in undemanded]
    ax_coup.bar(np.arange(len(undemanded)) + k * width, peaks, width, color=c,
                hatch=hatch, edgecolor='white' if hatch else c, label=label)
    ax_coup.set_xticks(np.arange(len(undemanded)) + 0.4 - width / 2,
                       [f'{d} ({"deg" if DOF_NAMES.index(d) in ANGULAR_DOFS else "mm"})'
                        for d in undemanded])
    fb = [metrics['legs'][f'leg_{i + 1}']['feedback_rms_a'] or 0.0 for i in range(N_LEGS)]
    ax_cur.bar(np.arange(N_LEGS) + k * width, fb, width, color=c, hatch=hatch,
               edgecolor='white' if hatch else c, label=label)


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
        _compare_one(axes.ravel(), k, run, label, metrics[k], j, scale, comp[k], width)
    ax_cur.set_xticks(np.arange(N_LEGS) + 0.4 - width / 2, [f'leg {i + 1}' for i in range(N_LEGS)])
    ax_cur.set_yscale('log')
    ax_pose.set(xlabel='time (s)', ylabel=f'{main_name} ({unit})', title=f'{main_name} motion')
    ax_err.set(xlabel='time (s)', ylabel=f'{main_name} error ({unit})', title='tracking error')
    ax_coup.set(ylabel='peak excursion (mm; deg for rotations)',
                title='coupled motion, undemanded DOFs (unit under each bar)')
    ax_cur.set(ylabel='RMS feedback current (A, log)',
               title='feedback current (what the model leaves to the PID)')
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    ax_pose.legend(fontsize=7)           # one legend: colours and styles mean the same in all
    scenario, subtitle = run_caption(runs[0], settings=False)
    fig.suptitle(f'Feedforward models and compensation compared — {scenario}\n{subtitle}',
                 fontsize=9)
    fig.tight_layout()
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
