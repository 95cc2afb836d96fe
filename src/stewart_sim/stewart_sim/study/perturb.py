"""``stewart-sim perturb``: draw an as-built platform file from a tolerance spec.

A thin command over :mod:`stewart_model.asbuilt`::

    stewart-sim perturb --tolerances TOL.yaml --seed N -o asbuilt.yaml [--nominal YAML]
    stewart-sim perturb --worst-case MM [--pattern surge_under_heave] -o asbuilt.yaml

The first form is :func:`~stewart_model.asbuilt.draw_as_built` (one seed, one platform, bit for
bit), the second :func:`~stewart_model.asbuilt.worst_case_as_built` (every joint ``MM`` off
along the pattern that maximises a coupled motion; ``--worst-case 5.3`` is the 2.5 % case of
issue #12). Either writes an ordinary platform YAML file
(:func:`~stewart_model.asbuilt.write_as_built`: a header saying how it was made) that
``stewart-sim run --plant-params`` takes, and prints the largest errors drawn and the
quasi-static coupled motions they cause against the nominal controller
(:func:`~stewart_model.asbuilt.static_pose_error`).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ['add_parser', 'perturb', 'describe_platform', 'main']


def perturb(out: Path, *, nominal: str | None = None, tolerances: str | None = None,
            seed: int | None = None, worst_case_mm: float | None = None,
            pattern: str = 'surge_under_heave') -> Any:
    """Draw (or build the worst case of) an as-built platform and write it to ``out``.

    Parameters
    ----------
    out : Path
        Platform YAML file to write.
    nominal : str, optional
        Nominal platform file (default: the installed ``platform.yaml``).
    tolerances, seed : str, int
        Tolerance spec YAML and seed of a random draw (both, or ``worst_case_mm``).
    worst_case_mm : float, optional
        Amplitude of the deterministic worst-case joint pattern [mm].
    pattern : str
        Name of the worst-case pattern (:data:`stewart_model.asbuilt.WORST_CASE_PATTERNS`).

    Returns
    -------
    PlatformParams
        The as-built parameters written.

    Raises
    ------
    stewart_model.errors.ParameterError
        Bad spec, seed or amplitude, or both or neither of the two forms.
    """
    from stewart_model import default_params_path, load_params
    from stewart_model.asbuilt import (draw_as_built, load_tolerance_spec, worst_case_as_built,
                                       write_as_built)
    from stewart_model.errors import ParameterError

    nominal_params = load_params(nominal or default_params_path())
    if worst_case_mm is not None:
        if tolerances is not None or seed is not None:
            raise ParameterError('--worst-case: takes no --tolerances or --seed (the pattern '
                                 'is deterministic).')
        params = worst_case_as_built(nominal_params, worst_case_mm, pattern)
        write_as_built(params, out, pattern=f'{pattern}, {worst_case_mm:g} mm',
                       note=[f'nominal: {nominal or default_params_path()}'])
        return params
    if tolerances is None or seed is None:
        raise ParameterError('perturb: give --tolerances TOL.yaml and --seed N, or '
                             '--worst-case MM.')
    if seed < 0:
        raise ParameterError(f'--seed: must be >= 0, got {seed}.')
    spec = load_tolerance_spec(tolerances)
    params = draw_as_built(nominal_params, spec, seed)
    write_as_built(params, out, seed=seed, spec=spec,
                   note=[f'nominal: {nominal or default_params_path()}'])
    return params


def describe_platform(asbuilt: Any, nominal: Any) -> list[str]:
    """Describe the largest errors of ``asbuilt`` against ``nominal``, as lines.

    With their quasi-static coupling (the legs servoed exactly to the nominal controller's
    lengths).
    """
    from stewart_model import build_platform
    from stewart_model.asbuilt import WORST_CASE_PATTERNS, static_pose_error

    true, model = build_platform(asbuilt), build_platform(nominal)
    dB = true.base_joints_world - model.base_joints_world
    dT = true.top_joints_platform - model.top_joints_platform
    do = true.encoder_offsets_m - model.encoder_offsets_m
    lines = [f'joint errors: max {1e3 * max(np.abs(dB).max(), np.abs(dT).max()):.3f} mm, RMS '
             f'{1e3 * math.sqrt(float(np.mean(np.concatenate([dB, dT]) ** 2))):.3f} mm; '
             f'encoder offsets max {1e3 * np.abs(do).max():.3f} mm']
    zero = static_pose_error(true, model, np.zeros(6))
    lines.append(f'static offset at the neutral pose: x {1e3 * zero[0]:+.3f} mm, y '
                 f'{1e3 * zero[1]:+.3f} mm, z {1e3 * zero[2]:+.3f} mm, roll '
                 f'{math.degrees(zero[3]):+.4f} deg, pitch {math.degrees(zero[4]):+.4f} deg, '
                 f'yaw {math.degrees(zero[5]):+.4f} deg')
    for name, (dof, demand) in WORST_CASE_PATTERNS.items():
        q = np.asarray(demand, dtype=float)
        coupled = static_pose_error(true, model, q)[dof] - zero[dof]
        main = int(np.argmax(np.abs(q)))     # the pattern's one demanded DOF
        ref = abs(q[main])
        if main < 3:
            lines.append(f'quasi-static {name}: {1e3 * coupled:+.3f} mm '
                         f'({100.0 * abs(coupled) / ref:.3f} % of the demand)')
        else:
            lines.append(f'quasi-static {name}: {1e3 * coupled:+.3f} mm '
                         f'({1e3 * abs(coupled) / math.degrees(ref):.4f} mm/deg)')
    return lines


def add_parser(sub: Any, formatter: Any = argparse.ArgumentDefaultsHelpFormatter) -> None:
    """Add the ``perturb`` sub-command to ``stewart-sim``'s sub-parsers."""
    from stewart_model.asbuilt import WORST_CASE_PATTERNS

    p = sub.add_parser('perturb', formatter_class=formatter,
                       help='draw an as-built platform file from a tolerance spec (or the '
                       'worst-case pattern)', description=__doc__)
    p.add_argument('--tolerances', metavar='TOL.yaml',
                   help='tolerance spec (see stewart_model config/tolerances.yaml)')
    p.add_argument('--seed', type=int, help='seed of the draw (same seed, same platform)')
    p.add_argument('--worst-case', type=float, metavar='MM', dest='worst_case_mm',
                   help='instead of a draw: every joint MM off along the worst-case pattern')
    p.add_argument('--pattern', default='surge_under_heave', choices=list(WORST_CASE_PATTERNS),
                   help='the coupled motion --worst-case maximises')
    p.add_argument('--nominal', metavar='YAML',
                   help='nominal platform file (default: the installed platform.yaml)')
    p.add_argument('-o', '--output', required=True, metavar='YAML',
                   help='as-built platform file to write')
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Run ``stewart-sim perturb`` (parsed arguments); 0 on success, 1 on a bad input."""
    from stewart_model import default_params_path, load_params
    from stewart_model.errors import StewartError

    out = Path(args.output)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)   # e.g. -o runs/asbuilt.yaml, fresh clone
        params = perturb(out, nominal=args.nominal, tolerances=args.tolerances, seed=args.seed,
                         worst_case_mm=args.worst_case_mm, pattern=args.pattern)
        lines = describe_platform(params, load_params(args.nominal or default_params_path()))
    except (StewartError, OSError) as err:
        print(f'stewart-sim perturb: {err}', file=sys.stderr)
        return 1
    for line in lines:
        print(f'[stewart-sim] {line}')
    print(f'as-built platform: {out.resolve()}')
    return 0
