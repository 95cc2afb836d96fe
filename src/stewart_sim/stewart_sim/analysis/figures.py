"""Figures of a run (the paper's Figures 3a-d / 4a-d layout) and of several runs compared.

PNG files through matplotlib's Agg backend (imported on first use, so the metrics need no
matplotlib); the quantities are those of :mod:`.metrics`.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from stewart_model.feedforward import FEEDFORWARD_MODELS
from stewart_model.rotations import wrap_angle
from stewart_sim.analysis.load import (ANGULAR_DOFS, DOF_NAMES, LINEAR_DOFS, N_LEGS, RunData,
                                       load_run)
from stewart_sim.analysis.metrics import _scaled, align, compute_metrics

__all__ = ['write_figures', 'compare_figure', 'MODEL_COLORS', 'COMPENSATION_STYLES']

Array = NDArray[np.float64]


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
    title = run.path.name
    paths = []
    for name, series_attr, units, label in (
            ('fig_a_pose.png', 'pose', ('mm', 'deg'), 'Pose'),
            ('fig_b_velocity.png', 'twist', ('mm/s', 'deg/s'), 'Velocity')):
        fig = _motion_figure(plt, run, series_attr, units, label)
        paths.append(_save(plt, fig, out / f'{prefix}{name}', dpi))
    paths.append(_save(plt, _leg_force_figure(plt, run, title),
                       out / f'{prefix}fig_c_leg_forces.png', dpi))
    paths.append(_save(plt, _currents_figure(plt, run, title),
                       out / f'{prefix}fig_d_currents.png', dpi))
    return paths


def _save(plt: Any, fig: Any, path: Path, dpi: int) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _motion_figure(plt: Any, run: RunData, series_attr: str, units: tuple[str, str],
                   label: str) -> Any:
    """Figure (a) or (b): translations and rotations of ``pose`` or ``twist``, demand dotted."""
    t0 = run.t0_ns
    td, tt = _time_s(run.demand.stamp_ns, t0), _time_s(run.true.stamp_ns, t0)
    scales = (1e3, math.degrees(1.0))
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
    axes[0].set_title(f'{label} of the platform centre — {run.path.name}')
    return fig


def _leg_force_figure(plt: Any, run: RunData, title: str) -> Any:
    """Figure (c): the leg forces."""
    fig, ax = plt.subplots(figsize=(8, 4))
    tl = _time_s(run.legs.stamp_ns, run.t0_ns)
    for i in range(N_LEGS):
        if len(tl):
            ax.plot(tl, run.legs.force_n[:, i], color=_COLORS[i], label=f'leg {i + 1}')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('leg force (N)')
    ax.set_title(f'Leg forces — {title}')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    return fig


def _currents_figure(plt: Any, run: RunData, title: str) -> Any:
    """Figure (d): total, feedforward and feedback currents per leg."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    tc = _time_s(run.currents.stamp_ns, run.t0_ns)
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
