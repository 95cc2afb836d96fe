"""Results tables across runs: the paper's claims, measured (pure, no rclpy).

A sweep runs each scenario for each feedforward model with coupling compensation off and on;
:func:`summarise` reduces one run's ``metrics.json`` (see :mod:`stewart_sim.analysis.metrics`)
to the figures the paper argues about, and :func:`markdown_table` / :func:`update_readme` put them
into the README between the ``<!-- results:begin -->`` and ``<!-- results:end -->`` markers, so
the README's Results section is always the tool's output, never hand-pasted.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

__all__ = ['summarise', 'markdown_table', 'update_readme', 'BEGIN_MARK', 'END_MARK']

BEGIN_MARK = '<!-- results:begin -->'
END_MARK = '<!-- results:end -->'
_ANGULAR = ('roll', 'pitch', 'yaw')


def _mean(values: Sequence[float | None]) -> float:
    """Mean of the values present (a bag without currents gives None per leg: NaN)."""
    present = [v for v in values if v is not None]
    return sum(present) / len(present) if present else math.nan


def _largest(metrics: Mapping[str, Any], dofs: Sequence[str], scale: float) -> float | None:
    """Largest |static offset| over ``dofs`` times ``scale`` (None without the entry)."""
    offsets = metrics.get('static_offset') or {}
    values = [abs(offsets[d]['value']) for d in dofs
              if d in offsets and offsets[d]['value'] is not None]
    return max(values) * scale if values else None


def summarise(metrics: Mapping[str, Any], label: Mapping[str, Any]) -> dict[str, Any]:
    """Reduce one run's metrics to one table row.

    Returns main DOF, its RMS/max tracking error (mm or deg), the largest coupled motion in an
    undemanded DOF (from the settled pose at motion start, see
    :mod:`stewart_sim.analysis.metrics`; as % of the demanded amplitude for the same kind of
    DOF, plus mm per degree of the main DOF
    when that is angular), the largest static offset at the settled pose (translation mm,
    rotation deg; reported apart from the coupling), feedforward/feedback current RMS (mean
    over legs, A), peak current (A) and saturation events.
    """
    main = metrics['main_dof']
    scale, unit = (180.0 / math.pi, 'deg') if main in _ANGULAR else (1000.0, 'mm')
    tr = metrics['tracking'][main]
    coupled = {k: v for k, v in metrics['coupling'].items() if k not in metrics['demanded_dofs']}
    lin = max(((k, v) for k, v in coupled.items() if k not in _ANGULAR),
              key=lambda kv: kv[1]['peak_excursion'], default=None)
    ang = max(((k, v) for k, v in coupled.items() if k in _ANGULAR),
              key=lambda kv: kv[1]['peak_excursion'], default=None)
    legs = list(metrics['legs'].values())
    row = {
        **label,
        'main_dof': main,
        'tracking_unit': unit,
        'rms_error': tr['rms_error'] * scale,
        'max_error': tr['max_abs_error'] * scale,
        'coupled_translation_dof': lin[0] if lin else None,
        'coupled_translation_mm': lin[1]['peak_excursion'] * 1000.0 if lin else None,
        'coupled_translation_percent': lin[1].get('percent') if lin else None,
        'coupled_rotation_dof': ang[0] if ang else None,
        'coupled_rotation_deg': math.degrees(ang[1]['peak_excursion']) if ang else None,
        'coupled_rotation_percent': ang[1].get('percent') if ang else None,
        'static_offset_translation_mm': _largest(metrics, ('x', 'y', 'z'), 1000.0),
        'static_offset_rotation_deg': _largest(metrics, _ANGULAR, 180.0 / math.pi),
        'ff_rms_a': _mean([leg['feedforward_rms_a'] for leg in legs]),
        'fb_rms_a': _mean([leg['feedback_rms_a'] for leg in legs]),
        'peak_current_a': max((leg['peak_total_a'] for leg in legs
                               if leg['peak_total_a'] is not None), default=math.nan),
        'saturation_events': metrics['saturation']['events'],
    }
    if main in _ANGULAR and lin:
        amp_deg = math.degrees(metrics['amplitudes'][main]['value'])
        row['translation_mm_per_deg'] = row['coupled_translation_mm'] / amp_deg
    return row


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return '–'
    if isinstance(value, float):
        if math.isnan(value):
            return '–'
        return f'{value:.{digits}g}'
    return str(value)


def markdown_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """One Markdown table of summarised rows (scenario × model × compensation)."""
    head = ('| scenario | feedforward | compensation | RMS error | max error | '
            'largest coupled translation | largest coupled rotation | I_ff RMS (A) | '
            'I_fb RMS (A) | I_fb / I_ff | peak I (A) | sat. events |')
    lines = [head, '|' + '---|' * 12]
    for r in rows:
        unit = r['tracking_unit']
        lin = '–'
        if r.get('coupled_translation_dof'):
            lin = f"{r['coupled_translation_dof']} {_fmt(r['coupled_translation_mm'])} mm"
            if r.get('coupled_translation_percent') is not None:
                lin += f" ({_fmt(r['coupled_translation_percent'])} % of demand)"
            if r.get('translation_mm_per_deg') is not None:
                lin += f" ({_fmt(r['translation_mm_per_deg'])} mm/deg)"
        ang = '–'
        if r.get('coupled_rotation_dof'):
            ang = f"{r['coupled_rotation_dof']} {_fmt(r['coupled_rotation_deg'])} deg"
            if r.get('coupled_rotation_percent') is not None:
                ang += f" ({_fmt(r['coupled_rotation_percent'])} % of demand)"
        ratio = r['fb_rms_a'] / r['ff_rms_a'] if r['ff_rms_a'] else math.nan
        lines.append(
            f"| {r['scenario']} | {r['feedforward_model']} | {r['compensation']} | "
            f"{_fmt(r['rms_error'])} {unit} ({r['main_dof']}) | {_fmt(r['max_error'])} {unit} | "
            f"{lin} | {ang} | {_fmt(r['ff_rms_a'])} | {_fmt(r['fb_rms_a'])} | {_fmt(ratio)} | "
            f"{_fmt(r['peak_current_a'])} | {r['saturation_events']} |")
    return '\n'.join(lines)


def update_readme(readme: Path, section: str, begin: str = BEGIN_MARK,
                  end_mark: str = END_MARK) -> bool:
    """Replace the text between two markers of ``readme``; False if the markers are missing.

    The default markers are the results section's; the robustness study has its own.
    """
    text = readme.read_text(encoding='utf-8')
    start, end = text.find(begin), text.find(end_mark)
    if start < 0 or end < start:
        return False
    new = text[:start + len(begin)] + '\n' + section.strip() + '\n' + text[end:]
    readme.write_text(new, encoding='utf-8')
    return True
