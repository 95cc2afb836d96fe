"""``stewart-sim study SPEC.yaml``: a Monte Carlo robustness study over as-built platforms.

The study is the factorial of

* **platforms**: groups of as-built platforms -- ``samples`` draws from a tolerance spec
  (:func:`stewart_model.asbuilt.draw_as_built`, sample ``i`` with seed ``seed + i``), the
  deterministic worst-case pattern (:func:`~stewart_model.asbuilt.worst_case_as_built`), or
  the nominal platform itself;
* **scenarios** (``config/scenarios.yaml``), **feedforward models**, **coupling compensation**
  off/on;
* **controller platform**: ``nominal`` (the drawing) or ``calibrated`` (identified from the
  bag of the ``calibration`` scenario run on that as-built platform, exactly the workflow
  ``stewart-sim run calibration`` + ``stewart-sim calibrate``).

Every run is one in-process scenario run through :func:`stewart_sim.engines.run.run_scenario` (the
code of ``stewart-sim run --engine inprocess``, with the platform files and ``--set``
overrides of the spec) into a temporary bag, analysed by
:func:`stewart_sim.analysis.metrics.compute_metrics`: its metrics are those of the same run done by
hand (``test/study/test_study.py`` checks it). Runs and calibrations are tasks on a
:mod:`dask.distributed` cluster -- a :class:`~distributed.LocalCluster` on this machine's
cores by default (bound to 127.0.0.1), an existing cluster with ``--scheduler ADDRESS``. Tasks
get the platform files' contents, not paths, and return their results to this process, so
workers need the suite installed but no shared file system.

Output folder::

    spec.yaml                                   the spec as read (resolved)
    platforms/<group>/<i>/asbuilt.yaml          the plant of sample i (the drawn file)
    platforms/<group>/<i>/calibrated.yaml       its calibrated controller platform
    platforms/<group>/<i>/calibration.json      the calibration report
    runs/<group>/<i>/<scenario>/<model>_comp-<on|off>_ctrl-<nominal|calibrated>.json
    results.json, results.csv                   one row per run (results.summarise + labels)
    summary.md                                  statistics per configuration
    fig_<scenario>.png                          distributions: coupling, tracking, currents

Resumable: a platform, calibration or run whose file exists (with the same configuration) is
not done again, so an interrupted study continues where it stopped; ``--rerun`` ignores them.

Spec (YAML; every key but ``platforms`` optional)::

    platforms:                        # or top-level tolerances/samples/seed: one group
      - {name: kinematic, tolerances: {base_joint_mm: 2.0, top_joint_mm: 2.0}, samples: 8,
         seed: 100}                   # tolerances: a mapping or a tolerance YAML file
      - {name: worst_case, worst_case_mm: 5.3}      # pattern: surge_under_heave (default)
      - {name: nominal, nominal: true}
    nominal: platform.yaml            # the drawing (default: the installed platform.yaml)
    scenarios: [heave_300mm]
    feedforward_models: [enhanced]
    compensation: [off]
    controllers: [nominal]            # and/or calibrated
    set: [plant.initial_state=equilibrium]   # --set overrides of every run
    record_rate_hz: 0                 # --record-rate-hz of every run (0: every message)
    calibration: {scenario: calibration, set: [], record_rate_hz: 100, identified_std_mm: 1.0}
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

__all__ = ['StudyError', 'PlatformGroup', 'CalibrationSpec', 'StudySpec', 'Sample', 'RunKey',
           'study_spec_from_dict', 'load_study_spec', 'plan_samples', 'plan_runs',
           'run_one', 'calibrate_one', 'run_study', 'summarise_rows', 'write_outputs',
           'readme_section', 'ROBUSTNESS_BEGIN', 'ROBUSTNESS_END', 'add_parser', 'main']

ROBUSTNESS_BEGIN = '<!-- robustness:begin -->'
ROBUSTNESS_END = '<!-- robustness:end -->'
CONTROLLERS = ('nominal', 'calibrated')
COMPENSATIONS = ('off', 'on')
#: Columns of results.csv, in order (a row holds at least these; missing ones are empty).
ROW_FIELDS = (
    'group', 'sample', 'seed', 'scenario', 'feedforward_model', 'compensation', 'controller',
    'main_dof', 'tracking_unit', 'rms_error', 'max_error',
    'coupled_translation_dof', 'coupled_translation_mm', 'coupled_translation_percent',
    'translation_mm_per_deg', 'coupled_rotation_dof', 'coupled_rotation_deg',
    'coupled_rotation_percent', 'coupled_x_percent', 'coupled_y_percent',
    'coupled_translation_percent_from_first_sample', 'static_offset_translation_mm',
    'static_offset_rotation_deg', 'ff_rms_a', 'fb_rms_a', 'peak_current_a',
    'saturation_events', 'calibration_max_joint_error_mm', 'calibration_max_offset_error_mm',
    'wall_s')


class StudyError(Exception):
    """A bad study spec or a study that could not complete (the message says which and why)."""


# ------------------------------------------------------------------------------------- spec

@dataclass(frozen=True)
class PlatformGroup:
    """One group of plant platforms.

    Attributes
    ----------
    name : str
        Folder-safe name.
    kind : {'draw', 'worst_case', 'nominal'}
    tolerances : dict
        Tolerance spec as a mapping (``draw``; see :class:`stewart_model.asbuilt.ToleranceSpec`).
    samples : int
        Number of draws (``draw``; 1 otherwise).
    seed : int
        Seed of sample 0; sample ``i`` uses ``seed + i``.
    worst_case_mm : float
        Amplitude of the worst-case pattern [mm] (``worst_case``).
    pattern : str
        Name of the worst-case pattern.
    """

    name: str
    kind: str
    tolerances: dict = field(default_factory=dict)
    samples: int = 1
    seed: int = 0
    worst_case_mm: float = 0.0
    pattern: str = 'surge_under_heave'


@dataclass(frozen=True)
class CalibrationSpec:
    """How a calibrated controller platform is made for each sample (the bag workflow)."""

    scenario: str = 'calibration'
    overrides: tuple[str, ...] = ()
    record_rate_hz: float = 100.0
    identified_std_mm: float = 1.0


@dataclass(frozen=True)
class StudySpec:
    """A study: the factorial of the module docstring."""

    groups: tuple[PlatformGroup, ...]
    nominal: str = ''
    scenarios: tuple[str, ...] = ('heave_300mm',)
    feedforward_models: tuple[str, ...] = ('enhanced',)
    compensation: tuple[str, ...] = ('off',)
    controllers: tuple[str, ...] = ('nominal',)
    overrides: tuple[str, ...] = ()
    record_rate_hz: float = 0.0
    calibration: CalibrationSpec = CalibrationSpec()
    name: str = 'study'

    def to_dict(self) -> dict[str, Any]:
        """Plain data (YAML-ready), as :func:`study_spec_from_dict` reads it."""
        d = asdict(self)
        d['platforms'] = d.pop('groups')
        d['set'] = list(d.pop('overrides'))
        d['calibration']['set'] = list(d['calibration'].pop('overrides'))
        return d


_TOP_KEYS = ('name', 'platforms', 'tolerances', 'samples', 'seed', 'nominal', 'scenarios',
             'feedforward_models', 'compensation', 'controllers', 'set', 'record_rate_hz',
             'calibration')
_GROUP_KEYS = ('name', 'tolerances', 'samples', 'seed', 'worst_case_mm', 'pattern', 'nominal')
_CAL_KEYS = ('scenario', 'set', 'record_rate_hz', 'identified_std_mm')


def _strings(value: Any, key: str, valid: Sequence[str] | None = None) -> tuple[str, ...]:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not items or \
            not all(isinstance(v, str) for v in items):
        raise StudyError(f'{key}: expected a name or a non-empty list of names, got {value!r}')
    if valid is not None:
        for v in items:
            if v not in valid:
                raise StudyError(f"{key}: '{v}' is not one of {', '.join(valid)}")
    return tuple(items)


def _unknown(data: Mapping[str, Any], valid: Sequence[str], where: str) -> None:
    bad = sorted(set(data) - set(valid))
    if bad:
        raise StudyError(f"{where}: unknown key '{bad[0]}'; valid keys: {', '.join(valid)}")


def _group(data: Mapping[str, Any], index: int, base: Path | None) -> PlatformGroup:
    from stewart_model.asbuilt import (WORST_CASE_PATTERNS, load_tolerance_spec,
                                       tolerance_spec_from_dict)
    from stewart_model.errors import ParameterError

    where = f'platforms[{index}]'
    if not isinstance(data, Mapping):
        raise StudyError(f'{where}: expected a mapping, got {data!r}')
    _unknown(data, _GROUP_KEYS, where)
    name = str(data.get('name', f'group{index}'))
    if not name or any(c in name for c in '/\\ ') or name.startswith('.'):
        raise StudyError(f'{where}.name: {name!r} must be a folder name (no /, \\, spaces)')
    kinds = [k for k in ('tolerances', 'worst_case_mm', 'nominal') if data.get(k) not in
             (None, False)]
    if len(kinds) != 1:
        raise StudyError(f'{where} ({name}): give exactly one of tolerances, worst_case_mm or '
                         f'nominal: true; got {kinds or "none"}')
    try:
        if kinds[0] == 'tolerances':
            tol = data['tolerances']
            if isinstance(tol, str):
                path = Path(tol) if Path(tol).is_absolute() or base is None else base / tol
                spec = load_tolerance_spec(path)
            else:
                spec = tolerance_spec_from_dict(tol)
            samples = data.get('samples', 1)
            seed = data.get('seed', 0)
            if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
                raise StudyError(f'{where}.samples: expected an integer >= 1, got {samples!r}')
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise StudyError(f'{where}.seed: expected an integer >= 0, got {seed!r}')
            return PlatformGroup(name, 'draw', spec.to_dict(), samples, seed)
        if kinds[0] == 'worst_case_mm':
            amp = data['worst_case_mm']
            pattern = data.get('pattern', 'surge_under_heave')
            if pattern not in WORST_CASE_PATTERNS:
                raise StudyError(f"{where}.pattern: '{pattern}' is not one of "
                                 f"{', '.join(WORST_CASE_PATTERNS)}")
            if isinstance(amp, bool) or not isinstance(amp, (int, float)) or \
                    not (math.isfinite(amp) and amp >= 0):
                raise StudyError(f'{where}.worst_case_mm: expected a number >= 0, got {amp!r}')
            return PlatformGroup(name, 'worst_case', worst_case_mm=float(amp), pattern=pattern)
        if data.get('nominal') is not True:
            raise StudyError(f'{where}.nominal: expected true, got {data.get("nominal")!r}')
        return PlatformGroup(name, 'nominal')
    except ParameterError as err:
        raise StudyError(f'{where} ({name}): {err}') from None


def study_spec_from_dict(data: Mapping[str, Any], base: Path | None = None) -> StudySpec:
    """Build and validate a :class:`StudySpec` from a mapping (the YAML's contents).

    Parameters
    ----------
    data : mapping
        See the module docstring.
    base : Path, optional
        Folder relative file names (nominal, tolerance files) are resolved against.

    Raises
    ------
    StudyError
        Unknown key, bad value, unknown scenario or model (the valid ones are listed).
    """
    from stewart_control.controller import FEEDFORWARD_MODELS
    from stewart_sim.engines.scenario import ScenarioError, load_scenarios, parse_override

    if not isinstance(data, Mapping):
        raise StudyError(f'study spec: expected a mapping, got {data!r}')
    _unknown(data, _TOP_KEYS, 'study spec')
    if 'platforms' in data:
        if any(k in data for k in ('tolerances', 'samples', 'seed')):
            raise StudyError('study spec: give platforms, or tolerances/samples/seed (one '
                             'group), not both')
        raw_groups = data['platforms']
        if not isinstance(raw_groups, list) or not raw_groups:
            raise StudyError(f'platforms: expected a non-empty list, got {raw_groups!r}')
    elif 'tolerances' in data:
        raw_groups = [{'name': 'asbuilt', 'tolerances': data['tolerances'],
                       'samples': data.get('samples', 1), 'seed': data.get('seed', 0)}]
    else:
        raise StudyError('study spec: no platforms (give platforms: [...] or tolerances:)')
    groups = tuple(_group(g, i, base) for i, g in enumerate(raw_groups))
    names = [g.name for g in groups]
    if len(set(names)) != len(names):
        raise StudyError(f'platforms: group names must differ, got {names}')
    nominal = data.get('nominal') or ''
    if nominal:
        path = Path(nominal) if Path(nominal).is_absolute() or base is None else base / nominal
        if not path.is_file():
            raise StudyError(f'nominal: no file {path}')
        nominal = str(path.resolve())
    scenarios_table = load_scenarios()
    scenarios = _strings(data.get('scenarios', ['heave_300mm']), 'scenarios',
                         list(scenarios_table))
    models = _strings(data.get('feedforward_models', ['enhanced']), 'feedforward_models',
                      FEEDFORWARD_MODELS)
    raw = data.get('compensation', ['off'])
    raw = raw if isinstance(raw, list) else [raw]
    # YAML 1.1 reads unquoted on/off as booleans
    comps = _strings([('on' if v else 'off') if isinstance(v, bool) else v for v in raw],
                     'compensation', COMPENSATIONS)
    controllers = _strings(data.get('controllers', ['nominal']), 'controllers', CONTROLLERS)
    overrides = tuple(str(x) for x in (data.get('set') or []))
    cal = data.get('calibration') or {}
    if not isinstance(cal, Mapping):
        raise StudyError(f'calibration: expected a mapping, got {cal!r}')
    _unknown(cal, _CAL_KEYS, 'calibration')
    cal_spec = CalibrationSpec(str(cal.get('scenario', 'calibration')),
                               tuple(str(x) for x in (cal.get('set') or [])),
                               float(cal.get('record_rate_hz', 100.0)),
                               float(cal.get('identified_std_mm', 1.0)))
    if 'calibrated' in controllers and cal_spec.scenario not in scenarios_table:
        raise StudyError(f"calibration.scenario: unknown scenario '{cal_spec.scenario}'; valid: "
                         f"{', '.join(scenarios_table)}")
    try:
        for item in (*overrides, *cal_spec.overrides):
            parse_override(item)
    except ScenarioError as err:
        raise StudyError(f'set: {err}') from None
    rate = data.get('record_rate_hz', 0.0)
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or rate < 0:
        raise StudyError(f'record_rate_hz: expected a number >= 0, got {rate!r}')
    return StudySpec(groups, nominal, scenarios, models, comps, controllers, overrides,
                     float(rate), cal_spec, str(data.get('name', 'study')))


def load_study_spec(path: str | os.PathLike[str]) -> StudySpec:
    """Read a study spec YAML file (relative paths in it are relative to the file)."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except OSError as err:
        raise StudyError(f'cannot read the study spec {path}: {err}') from None
    except yaml.YAMLError as err:
        raise StudyError(f'{path}: not YAML ({err})') from None
    try:
        return study_spec_from_dict(data or {}, path.parent)
    except StudyError as err:
        raise StudyError(f'{path}: {err}') from None


# -------------------------------------------------------------------------------------- plan

@dataclass(frozen=True)
class Sample:
    """One plant platform of the study."""

    group: str
    index: int
    seed: int | None
    folder: Path                # platforms/<group>/<i>

    @property
    def label(self) -> str:
        """``group/index``."""
        return f'{self.group}/{self.index:03d}'


@dataclass(frozen=True)
class RunKey:
    """One run of the factorial."""

    group: str
    index: int
    scenario: str
    feedforward_model: str
    compensation: str
    controller: str

    @property
    def relative_path(self) -> Path:
        """Result file, relative to the study folder."""
        return (Path('runs') / self.group / f'{self.index:03d}' / self.scenario
                / f'{self.feedforward_model}_comp-{self.compensation}_ctrl-{self.controller}'
                  '.json')

    @property
    def label(self) -> str:
        """A readable one-line name."""
        return (f'{self.group}/{self.index:03d} {self.scenario} {self.feedforward_model} '
                f'comp {self.compensation} ctrl {self.controller}')


def plan_samples(spec: StudySpec, out: Path) -> list[Sample]:
    """Return the plant platforms of the study, in order."""
    samples = []
    for g in spec.groups:
        for i in range(g.samples):
            samples.append(Sample(g.name, i, g.seed + i if g.kind == 'draw' else None,
                                  out / 'platforms' / g.name / f'{i:03d}'))
    return samples


def plan_runs(spec: StudySpec) -> list[RunKey]:
    """Every run of the factorial, in a fixed order."""
    return [RunKey(g.name, i, s, m, c, k) for g in spec.groups for i in range(g.samples)
            for s in spec.scenarios for m in spec.feedforward_models
            for c in spec.compensation for k in spec.controllers]


def _nominal_path(spec: StudySpec) -> Path:
    from stewart_model import default_params_path

    return Path(spec.nominal) if spec.nominal else default_params_path()


def _write_platform(spec: StudySpec, sample: Sample) -> Path:
    """Write (or keep) ``asbuilt.yaml`` of a sample; return its path."""
    from stewart_model import load_params
    from stewart_model.asbuilt import (draw_as_built, tolerance_spec_from_dict,
                                       worst_case_as_built, write_as_built)

    path = sample.folder / 'asbuilt.yaml'
    if path.is_file():
        return path
    sample.folder.mkdir(parents=True, exist_ok=True)
    group = next(g for g in spec.groups if g.name == sample.group)
    nominal_path = _nominal_path(spec)
    nominal = load_params(nominal_path)
    tmp = path.with_suffix('.tmp')
    if group.kind == 'draw':
        tol = tolerance_spec_from_dict(group.tolerances)
        write_as_built(draw_as_built(nominal, tol, int(sample.seed or 0)), tmp,
                       seed=sample.seed, spec=tol, note=[f'nominal: {nominal_path}',
                                                         f'study sample {sample.label}'])
    elif group.kind == 'worst_case':
        write_as_built(worst_case_as_built(nominal, group.worst_case_mm, group.pattern), tmp,
                       pattern=f'{group.pattern}, {group.worst_case_mm:g} mm',
                       note=[f'nominal: {nominal_path}', f'study sample {sample.label}'])
    else:
        shutil.copyfile(nominal_path, tmp)
    tmp.replace(path)           # complete files only: an interrupted study resumes cleanly
    return path


def _plain(data: Any) -> Any:
    """Return ``data`` as it reads back from JSON (tuples become lists)."""
    return json.loads(json.dumps(data))


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


# ------------------------------------------------------------------------------------ tasks
# Top-level functions with plain arguments: what a dask worker runs (picklable, no paths of
# this machine needed beyond a temporary folder of its own).

def calibrate_one(plant_yaml: str, nominal_yaml: str, calibration: Mapping[str, Any]
                  ) -> dict[str, Any]:
    """Run the calibration scenario on a plant and calibrate from its bag (a worker task).

    Parameters
    ----------
    plant_yaml, nominal_yaml : str
        Contents of the plant's and the nominal platform files.
    calibration : mapping
        :class:`CalibrationSpec` as a dict.

    Returns
    -------
    dict
        ``calibrated_yaml`` (file contents), ``report`` (the calibration report), ``wall_s``.
    """
    from stewart_sim.study.calibrate import calibrate_bag
    from stewart_sim.engines.run import run_scenario

    wall0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix='stewart-study-cal-') as tmp:
        root = Path(tmp)
        (root / 'plant.yaml').write_text(plant_yaml, encoding='utf-8')
        (root / 'nominal.yaml').write_text(nominal_yaml, encoding='utf-8')
        run_scenario(calibration['scenario'], root / 'run', engine='inprocess',
                     plant_params=str(root / 'plant.yaml'),
                     controller_params=str(root / 'nominal.yaml'),
                     overrides=list(calibration['overrides']),
                     record_rate_hz=float(calibration['record_rate_hz']), analyse=False,
                     quiet=True)
        report = calibrate_bag(root / 'run' / 'bag', root / 'calibrated.yaml',
                               nominal=root / 'nominal.yaml',
                               identified_std_m=1e-3 * float(calibration['identified_std_mm']))
        # the header names the bag and files: this task's temporary folder, not data; a
        # placeholder keeps the file (and the runs that use it) the same from run to run
        text = (root / 'calibrated.yaml').read_text(encoding='utf-8').replace(
            str(root.resolve()), '<calibration task>').replace(str(root), '<calibration task>')
        report = json.loads(json.dumps(report).replace(str(root.resolve()), '<calibration task>'))
    return {'calibrated_yaml': text, 'report': report, 'wall_s': time.perf_counter() - wall0}


def run_one(key: Mapping[str, Any], plant_yaml: str, controller_yaml: str,
            overrides: Sequence[str], record_rate_hz: float,
            calibration: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """One scenario run, as ``stewart-sim run --engine inprocess`` does it, and its metrics.

    Parameters
    ----------
    key : mapping
        :class:`RunKey` as a dict.
    plant_yaml, controller_yaml : str
        Contents of the plant's and the controller's platform files.
    overrides, record_rate_hz
        ``--set`` items and ``--record-rate-hz`` of the run.
    calibration : mapping, optional
        The result of :func:`calibrate_one` (calibrated controller): its file replaces
        ``controller_yaml``.

    Returns
    -------
    dict
        ``key``, ``metrics`` (:func:`stewart_sim.analysis.metrics.compute_metrics` without the
        machine-specific ``bag``), ``wall_s`` (the run alone) and ``controller_sha256``.
    """
    from stewart_sim.analysis.load import load_run
    from stewart_sim.analysis.metrics import compute_metrics
    from stewart_sim.engines.run import run_scenario

    if calibration is not None:
        controller_yaml = calibration['calibrated_yaml']
    with tempfile.TemporaryDirectory(prefix='stewart-study-run-') as tmp:
        root = Path(tmp)
        (root / 'plant.yaml').write_text(plant_yaml, encoding='utf-8')
        (root / 'controller.yaml').write_text(controller_yaml, encoding='utf-8')
        result = run_scenario(key['scenario'], root / 'run', engine='inprocess',
                              feedforward_model=key['feedforward_model'],
                              compensation=key['compensation'] == 'on',
                              plant_params=str(root / 'plant.yaml'),
                              controller_params=str(root / 'controller.yaml'),
                              overrides=list(overrides), record_rate_hz=float(record_rate_hz),
                              analyse=False, quiet=True)
        metrics = compute_metrics(load_run(result.bag))
    metrics.pop('bag', None)
    return {'key': dict(key), 'metrics': metrics, 'wall_s': result.wall_time_s,
            'controller_sha256': _sha(controller_yaml)}


# ------------------------------------------------------------------------------------ rows

def _row(key: RunKey, sample: Sample, metrics: Mapping[str, Any],
         calibration: Mapping[str, Any] | None, wall_s: float) -> dict[str, Any]:
    from stewart_sim.analysis.results import summarise

    row = summarise(metrics, {'group': key.group, 'sample': key.index, 'seed': sample.seed,
                              'scenario': key.scenario,
                              'feedforward_model': key.feedforward_model,
                              'compensation': key.compensation, 'controller': key.controller})
    coupling = metrics.get('coupling', {})
    row['coupled_x_percent'] = (coupling.get('x') or {}).get('percent')
    row['coupled_y_percent'] = (coupling.get('y') or {}).get('percent')
    lin = row.get('coupled_translation_dof')
    row['coupled_translation_percent_from_first_sample'] = (
        (coupling.get(lin) or {}).get('percent_from_first_sample') if lin else None)
    truth = (calibration or {}).get('truth') if key.controller == 'calibrated' else None
    row['calibration_max_joint_error_mm'] = truth['max_joint_error_mm'] if truth else None
    row['calibration_max_offset_error_mm'] = truth['max_offset_error_mm'] if truth else None
    row['wall_s'] = round(float(wall_s), 3)
    return row


# ------------------------------------------------------------------------------------ run

@dataclass
class StudyResult:
    """What :func:`run_study` did."""

    out: Path
    rows: list[dict[str, Any]]
    computed_runs: int = 0
    resumed_runs: int = 0
    computed_calibrations: int = 0
    resumed_calibrations: int = 0
    failures: list[str] = field(default_factory=list)
    outputs: list[Path] = field(default_factory=list)


class _Progress:
    """A text progress bar on a stream (a line per update when it is not a terminal)."""

    def __init__(self, total: int, stream: Any = None, width: int = 30) -> None:
        self.total, self.done, self.width = total, 0, width
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.t0 = time.monotonic()

    def update(self, what: str) -> None:
        self.done += 1
        frac = self.done / max(self.total, 1)
        fill = int(round(frac * self.width))
        elapsed = time.monotonic() - self.t0
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        line = (f'study [{"#" * fill}{"." * (self.width - fill)}] {self.done}/{self.total} '
                f'({100 * frac:.0f} %), {elapsed:.0f} s, eta {eta:.0f} s: {what}')
        if self.tty:
            self.stream.write('\r' + line[:160].ljust(160))
            if self.done == self.total:
                self.stream.write('\n')
        else:
            self.stream.write(line + '\n')
        self.stream.flush()


def _local_client(workers: int | None) -> tuple[Any, Any]:
    from distributed import Client, LocalCluster

    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address=None)
    return Client(cluster), cluster


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return None


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix('.tmp')
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + '\n', encoding='utf-8')
    tmp.replace(path)


def run_study(spec: StudySpec, out: str | os.PathLike[str], *, client: Any = None,
              scheduler: str | None = None, workers: int | None = None, rerun: bool = False,
              progress: Any = None, say: Callable[[str], None] | None = None) -> StudyResult:
    """Run (or resume) a study and write its outputs (module docstring).

    Parameters
    ----------
    spec : StudySpec
    out : path
        Study folder.
    client : distributed.Client, optional
        Use this client; else connect to ``scheduler``, else start a LocalCluster of
        ``workers`` processes (default: the machine's cores) on 127.0.0.1.
    rerun : bool
        Ignore existing calibrations and run results (platform files are kept: they are
        the study's samples).
    progress : stream, optional
        Where the progress bar goes (default stderr).
    say : callable, optional
        Status lines (default: print to stdout).
    """
    from distributed import as_completed

    say = say or (lambda text: print(f'[stewart-sim] {text}', flush=True))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    import yaml

    (out / 'spec.yaml').write_text(yaml.safe_dump(spec.to_dict(), sort_keys=False),
                                   encoding='utf-8')
    samples = plan_samples(spec, out)
    by_sample = {(s.group, s.index): s for s in samples}
    plant_text = {}
    for s in samples:
        plant_text[(s.group, s.index)] = _write_platform(spec, s).read_text(encoding='utf-8')
    nominal_text = _nominal_path(spec).read_text(encoding='utf-8')
    runs = plan_runs(spec)
    result = StudyResult(out, [])
    calibrations: dict[tuple[str, int], Any] = {}     # (group, i) -> dict or future
    need_cal = 'calibrated' in spec.controllers
    todo_cal = []
    if need_cal:
        for s in samples:
            cal_file, rep_file = s.folder / 'calibrated.yaml', s.folder / 'calibration.json'
            rep = None if rerun else _read_json(rep_file)
            if rep is not None and cal_file.is_file() and rep.get('plant_sha256') == _sha(
                    plant_text[(s.group, s.index)]) and rep.get('calibration') == _plain(
                    asdict(spec.calibration)):
                calibrations[(s.group, s.index)] = {
                    'calibrated_yaml': cal_file.read_text(encoding='utf-8'),
                    'report': rep['report']}
                result.resumed_calibrations += 1
            else:
                todo_cal.append(s)
    todo_runs, done = [], {}
    for key in runs:
        cal = calibrations.get((key.group, key.index))
        controller = (nominal_text if key.controller == 'nominal' else
                      cal['calibrated_yaml'] if cal is not None else None)
        config = (_run_config(spec, key, plant_text[(key.group, key.index)], _sha(controller))
                  if controller is not None else None)
        stored = None if rerun else _read_json(out / key.relative_path)
        if stored is not None and stored.get('config') == config and config is not None:
            done[key] = stored
        else:
            todo_runs.append(key)
    result.resumed_runs = len(done)
    for key in todo_runs:
        if (out / key.relative_path).is_file() and not rerun:
            say(f'{key.label}: the stored result is for another configuration; running again')
    say(f'study {spec.name}: {len(samples)} platforms, {len(runs)} runs ({len(done)} done '
        f'before), {len(todo_cal) + result.resumed_calibrations if need_cal else 0} '
        f'calibrations ({result.resumed_calibrations} done before); output {out}')
    own = None
    if todo_cal or todo_runs:
        if client is None:
            if scheduler:
                from distributed import Client
                client = Client(scheduler)
                own = (client, None)
            else:
                client, cluster = _local_client(workers)
                own = (client, cluster)
        nworkers = len(client.scheduler_info().get('workers', {}))
        say(f'dask: {client.scheduler.address}, {nworkers} workers')
    bar = _Progress(len(todo_cal) + len(todo_runs), progress)
    try:
        futures: dict[Any, tuple[str, Any]] = {}
        cal_futures = {}
        cal_dict = asdict(spec.calibration)
        for s in todo_cal:
            # calibrations first: every calibrated-controller run waits for one
            f = client.submit(calibrate_one, plant_text[(s.group, s.index)], nominal_text,
                              cal_dict, priority=10, pure=False)
            cal_futures[(s.group, s.index)] = f
            futures[f] = ('cal', s)
        for key in todo_runs:
            pk = (key.group, key.index)
            cal = None
            if key.controller == 'calibrated':
                cal = cal_futures.get(pk, calibrations.get(pk))
            f = client.submit(run_one, asdict(key), plant_text[pk], nominal_text,
                              list(spec.overrides), spec.record_rate_hz, cal, pure=False)
            futures[f] = ('run', key)
        for f in (as_completed(list(futures)) if futures else ()):
            kind, what = futures[f]
            try:
                value = f.result()
            except Exception as err:  # noqa: BLE001 - one failed task must not end the study
                label = what.label
                result.failures.append(f'{kind} {label}: {type(err).__name__}: {err}')
                bar.update(f'FAILED {label}')
                continue
            if kind == 'cal':
                s = what
                pk = (s.group, s.index)
                (s.folder / 'calibrated.yaml').write_text(value['calibrated_yaml'],
                                                          encoding='utf-8')
                _write_json(s.folder / 'calibration.json', {
                    'plant_sha256': _sha(plant_text[pk]), 'calibration': cal_dict,
                    'wall_s': value['wall_s'], 'report': value['report']})
                calibrations[pk] = value
                result.computed_calibrations += 1
                truth = value['report'].get('truth') or {}
                bar.update(f'calibrated {s.label} (joints max error '
                           f'{truth.get("max_joint_error_mm", float("nan")):.3g} mm)')
            else:
                key = what
                pk = (key.group, key.index)
                stored = {'config': _run_config(spec, key, plant_text[pk],
                                                value['controller_sha256']), **value}
                _write_json(out / key.relative_path, stored)
                done[key] = stored
                result.computed_runs += 1
                bar.update(key.label)
    finally:
        if own is not None:
            own[0].close()
            if own[1] is not None:
                own[1].close()
    for key in runs:
        if key in done:
            pk = (key.group, key.index)
            cal = calibrations.get(pk)
            result.rows.append(_row(key, by_sample[pk], done[key]['metrics'],
                                    cal['report'] if isinstance(cal, dict) else None,
                                    done[key].get('wall_s', 0.0)))
    result.outputs = write_outputs(result.rows, out, spec)
    return result


def _run_config(spec: StudySpec, key: RunKey, plant_yaml: str,
                controller_sha256: str) -> dict[str, Any]:
    """Return what a run's result depends on (a stored result is reused only for the same)."""
    return _plain({'key': asdict(key), 'plant_sha256': _sha(plant_yaml),
                   'controller_sha256': controller_sha256, 'set': list(spec.overrides),
                   'record_rate_hz': spec.record_rate_hz})


# ---------------------------------------------------------------------------------- outputs

def _quantile(values: Sequence[float], q: float) -> float:
    import numpy as np

    return float(np.quantile(np.asarray(values, dtype=float), q)) if values else math.nan


def _coupling_value(row: Mapping[str, Any]) -> tuple[float | None, str]:
    """Return the coupling a row is judged by, and its unit.

    % of the demand for a linear main DOF (largest coupled translation), mm per degree for an
    angular one.
    """
    if row.get('tracking_unit') == 'deg':
        return row.get('translation_mm_per_deg'), 'mm/deg'
    return row.get('coupled_translation_percent'), '%'


def summarise_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Statistics per configuration (group, scenario, model, compensation, controller)."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        k = (r['group'], r['scenario'], r['feedforward_model'], r['compensation'],
             r['controller'])
        groups.setdefault(k, []).append(r)
    out = []
    for k, rs in groups.items():
        coupling = [v for v in (_coupling_value(r)[0] for r in rs) if v is not None]
        unit = _coupling_value(rs[0])[1]

        def col(name: str) -> list[float]:
            return [float(r[name]) for r in rs if r.get(name) is not None
                    and math.isfinite(float(r[name]))]
        out.append({
            'group': k[0], 'scenario': k[1], 'feedforward_model': k[2], 'compensation': k[3],
            'controller': k[4], 'n': len(rs), 'main_dof': rs[0]['main_dof'],
            'coupling_unit': unit, 'coupling_dof': rs[0].get('coupled_translation_dof'),
            'coupling_median': _quantile(coupling, 0.5), 'coupling_p90': _quantile(coupling, 0.9),
            'coupling_max': max(coupling) if coupling else math.nan,
            'static_offset_mm_median': _quantile(col('static_offset_translation_mm'), 0.5),
            'tracking_unit': rs[0]['tracking_unit'],
            'rms_error_median': _quantile(col('rms_error'), 0.5),
            'rms_error_max': max(col('rms_error'), default=math.nan),
            'fb_rms_a_median': _quantile(col('fb_rms_a'), 0.5),
            'ff_rms_a_median': _quantile(col('ff_rms_a'), 0.5),
            'peak_current_a_max': max(col('peak_current_a'), default=math.nan),
        })
    return out


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '–'
    if isinstance(v, float):
        return f'{v:.{digits}g}'
    return str(v)


def summary_table(stats: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table of :func:`summarise_rows`."""
    lines = ['| group | scenario | feedforward | comp. | controller | n | coupled (median / p90 / '
             'max) | static offset (median) | RMS tracking error (median / max) | I_fb RMS '
             '(A, median) | I_ff RMS (A, median) | peak I (A, max) |',
             '|' + '---|' * 12]
    for s in stats:
        lines.append(
            f"| {s['group']} | {s['scenario']} | {s['feedforward_model']} | "
            f"{s['compensation']} | {s['controller']} | {s['n']} | "
            f"{s['coupling_dof'] or ''} {_fmt(s['coupling_median'])} / {_fmt(s['coupling_p90'])}"
            f" / {_fmt(s['coupling_max'])} {s['coupling_unit']} | "
            f"{_fmt(s['static_offset_mm_median'])} mm | {_fmt(s['rms_error_median'])} / "
            f"{_fmt(s['rms_error_max'])} {s['tracking_unit']} ({s['main_dof']}) | "
            f"{_fmt(s['fb_rms_a_median'])} | {_fmt(s['ff_rms_a_median'])} | "
            f"{_fmt(s['peak_current_a_max'])} |")
    return '\n'.join(lines)


def _figure(rows: Sequence[Mapping[str, Any]], scenario: str, path: Path) -> Path:
    """Plot the distributions of one scenario's runs.

    Coupling, tracking error, feedback and feedforward current: one box (with the runs as
    dots) per configuration.
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    rs = [r for r in rows if r['scenario'] == scenario]
    configs: list[tuple] = []
    for r in rs:
        c = (r['group'], r['controller'], r['compensation'], r['feedforward_model'])
        if c not in configs:
            configs.append(c)
    unit = _coupling_value(rs[0])[1]
    track_unit = rs[0]['tracking_unit']
    panels = [
        (lambda r: _coupling_value(r)[0], f'coupled translation ({unit})', True),
        (lambda r: r.get('rms_error'), f'RMS tracking error, {rs[0]["main_dof"]} '
                                       f'({track_unit})', True),
        (lambda r: r.get('fb_rms_a'), 'feedback current RMS (A, mean of legs)', True),
        (lambda r: r.get('ff_rms_a'), 'feedforward current RMS (A, mean of legs)', False),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(max(8.0, 0.38 * len(configs) + 2), 13),
                             sharex=True)
    colors = {'nominal': 'tab:red', 'calibrated': 'tab:green'}
    for ax, (get, label, log) in zip(axes, panels):
        data = []
        for c in configs:
            vals = [get(r) for r in rs if (r['group'], r['controller'], r['compensation'],
                                           r['feedforward_model']) == c]
            data.append([float(v) for v in vals if v is not None and math.isfinite(float(v))
                         and (not log or float(v) > 0)])
        pos = np.arange(len(configs))
        ax.boxplot([d if d else [np.nan] for d in data], positions=pos, widths=0.6,
                   showfliers=False)
        for p, d, c in zip(pos, data, configs):
            jitter = np.linspace(-0.15, 0.15, len(d)) if len(d) > 1 else np.zeros(len(d))
            ax.plot(p + jitter, d, '.', color=colors.get(c[1], 'k'), alpha=0.6, markersize=4)
        if log:
            ax.set_yscale('log')
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3, which='both')
    axes[-1].set_xticks(np.arange(len(configs)),
                        [f'{g} | {k} | comp {c} | {m}' for g, k, c, m in configs],
                        rotation=90, fontsize=7)
    axes[0].set_title(f'{scenario}: distributions over the as-built platforms '
                      '(dots: runs; red: nominal controller, green: calibrated)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_outputs(rows: Sequence[Mapping[str, Any]], out: Path,
                  spec: StudySpec | None = None) -> list[Path]:
    """results.json/.csv, summary.md and the figures of a study folder; return the paths."""
    out = Path(out)
    written = []
    _write_json(out / 'results.json', list(rows))
    written.append(out / 'results.json')
    with open(out / 'results.csv', 'w', newline='', encoding='utf-8') as f:
        names = list(ROW_FIELDS) + sorted({k for r in rows for k in r} - set(ROW_FIELDS))
        w = csv.DictWriter(f, fieldnames=names, extrasaction='ignore')
        w.writeheader()
        for r in rows:
            w.writerow({k: ('' if r.get(k) is None else r.get(k)) for k in names})
    written.append(out / 'results.csv')
    stats = summarise_rows(rows)
    text = [f'# Study {spec.name if spec else out.name}', '',
            f'{len(rows)} runs; coupled: the largest coupled translation from the settled pose '
            '(% of the demanded amplitude for a linear demand, mm per degree for an angular '
            'one); static offset: the largest translation offset at the settled pose.', '',
            summary_table(stats), '']
    for scenario in sorted({r['scenario'] for r in rows}):
        fig = _figure(rows, scenario, out / f'fig_{scenario}.png')
        written.append(fig)
        text.append(f'![{scenario}]({fig.name})')
    (out / 'summary.md').write_text('\n'.join(text) + '\n', encoding='utf-8')
    written.append(out / 'summary.md')
    return written


def readme_section(rows: Sequence[Mapping[str, Any]], figures: Sequence[Path],
                   docs_rel: str, spec: StudySpec) -> str:
    """Write the README's robustness section.

    A compact table per scenario (median coupling per feedforward model, by group, controller
    and compensation) and the figures.
    """
    stats = summarise_rows(rows)
    models = list(spec.feedforward_models)
    groups_desc = []
    for g in spec.groups:
        if g.kind == 'draw':
            tol = ', '.join(f'{k} {v}' for k, v in g.tolerances.items()
                            if k != 'distribution' and v not in (0.0, [0.0, 0.0],
                                                                 [0.0, 0.0, 0.0]))
            groups_desc.append(f'**{g.name}**: {g.samples} draws (seeds {g.seed}..'
                               f'{g.seed + g.samples - 1}; {g.tolerances["distribution"]}, '
                               f'{tol})')
        elif g.kind == 'worst_case':
            groups_desc.append(f'**{g.name}**: the {g.pattern} pattern, {g.worst_case_mm:g} mm '
                               'on every joint')
        else:
            groups_desc.append(f'**{g.name}**: the nominal platform')
    lines = [f'Generated by `stewart-sim study` ({len(rows)} in-process runs): '
             + '; '.join(groups_desc) + '. Runs: '
             + ', '.join(f'`--set {o}`' for o in spec.overrides) + '.', '']
    for scenario in spec.scenarios:
        sc = [s for s in stats if s['scenario'] == scenario]
        if not sc:
            continue
        unit = sc[0]['coupling_unit']
        lines.append(f'**{scenario}** — largest coupled translation from the settled pose, '
                     f'median (max) over the platforms, {unit}; RMS tracking error median '
                     f'({sc[0]["tracking_unit"]}):')
        lines.append('')
        lines.append('| platforms | controller | comp. | ' + ' | '.join(
            f'{m}: coupled' for m in models) + ' | ' + ' | '.join(
            f'{m}: RMS error' for m in models) + ' |')
        lines.append('|' + '---|' * (3 + 2 * len(models)))
        for g in spec.groups:
            for k in spec.controllers:
                for c in spec.compensation:
                    cells = []
                    errs = []
                    for m in models:
                        s = next((x for x in sc if (x['group'], x['controller'],
                                                    x['compensation'], x['feedforward_model'])
                                  == (g.name, k, c, m)), None)
                        cells.append(f"{_fmt(s['coupling_median'])} ({_fmt(s['coupling_max'])})"
                                     if s else '–')
                        errs.append(_fmt(s['rms_error_median']) if s else '–')
                    lines.append(f'| {g.name} | {k} | {c} | ' + ' | '.join(cells) + ' | '
                                 + ' | '.join(errs) + ' |')
        lines.append('')
    for fig in figures:
        lines.append(f'![{fig.stem}]({docs_rel}/{fig.name})')
    return '\n'.join(lines)


# -------------------------------------------------------------------------------------- CLI

def add_parser(sub: Any, formatter: Any = argparse.ArgumentDefaultsHelpFormatter) -> None:
    """Add the ``study`` sub-command to ``stewart-sim``'s sub-parsers."""
    p = sub.add_parser('study', formatter_class=formatter,
                       help='Monte Carlo robustness study over as-built platforms (dask)',
                       description=__doc__)
    p.add_argument('spec', metavar='SPEC.yaml', help='study spec (module docstring)')
    p.add_argument('--out', help='study folder (default runs/study-<name>)')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='dask scheduler of an existing cluster (default: a local cluster)')
    p.add_argument('--workers', type=int, default=None,
                   help='local cluster: worker processes (default: the number of cores)')
    p.add_argument('--rerun', action='store_true',
                   help='run everything again (ignore the calibrations and runs present)')
    p.add_argument('--update-docs', metavar='DIR',
                   help='also copy summary, tables and figures into DIR (e.g. docs/robustness)')
    p.add_argument('--update-readme', metavar='README',
                   help='with --update-docs: rewrite the robustness section of README')
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Run ``stewart-sim study``; 0 on success, 1 on a bad spec or failed tasks."""
    from stewart_sim.analysis.results import update_readme

    try:
        spec = load_study_spec(args.spec)
    except StudyError as err:
        print(f'stewart-sim study: {err}', file=sys.stderr)
        return 1
    out = Path(args.out) if args.out else Path('runs') / f'study-{spec.name}'
    if args.workers is not None and args.workers < 1:
        print(f'stewart-sim study: --workers must be >= 1, got {args.workers}', file=sys.stderr)
        return 1
    try:
        result = run_study(spec, out, scheduler=args.scheduler, workers=args.workers,
                           rerun=args.rerun)
    except (StudyError, OSError, TimeoutError) as err:
        print(f'stewart-sim study: {err}', file=sys.stderr)
        return 1
    print(f'[stewart-sim] study: {result.computed_runs} runs computed, {result.resumed_runs} '
          f'resumed; {result.computed_calibrations} calibrations computed, '
          f'{result.resumed_calibrations} resumed')
    for failure in result.failures:
        print(f'stewart-sim study: {failure}', file=sys.stderr)
    if args.update_docs:
        docs = Path(args.update_docs)
        docs.mkdir(parents=True, exist_ok=True)
        figures = []
        for p in result.outputs:
            shutil.copy(p, docs / p.name)
            if p.suffix == '.png':
                figures.append(docs / p.name)
        print(f'[stewart-sim] copied the results and figures to {docs}')
        if args.update_readme:
            readme = Path(args.update_readme)
            rel = os.path.relpath(docs, readme.parent)
            section = readme_section(result.rows, figures, rel, spec)
            if not update_readme(readme, section, ROBUSTNESS_BEGIN, ROBUSTNESS_END):
                print(f'stewart-sim study: no robustness markers in {readme}', file=sys.stderr)
                return 1
            print(f'[stewart-sim] updated the robustness section of {readme}')
    print(f'study folder: {out.resolve()}')
    return 1 if result.failures else 0
