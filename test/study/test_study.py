"""`stewart-sim study`: a small spec end to end on a dask LocalCluster bound to 127.0.0.1.

* the spec is validated (unknown keys, scenarios, models, settings are refused by name);
* one as-built sample x heave (short) x enhanced x compensation off x nominal and calibrated
  controller (the calibrated one from a short six-DOF excitation bag): the study's metrics of
  each run equal those of the same run done directly with ``stewart-sim run --engine
  inprocess`` on the study's platform files, exactly;
* resumable: a second study does nothing, a deleted result is the one run again;
* outputs: results table (JSON, CSV), summary, distribution figure; ``--scheduler`` uses an
  existing cluster; ``--update-readme`` writes between the robustness markers.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from support.study_runs import FAST_EXCITATION, SHORT, set_args
from stewart_control.controller import FEEDFORWARD_MODELS
from stewart_sim.cli import main as cli
from stewart_sim.study.report import ROBUSTNESS_BEGIN, ROBUSTNESS_END
from stewart_sim.study.run import run_study
from stewart_sim.study.spec import StudyError, study_spec_from_dict

CALIBRATION_SET = list(FAST_EXCITATION)
RUN_SET = [*SHORT, 'plant.initial_state=equilibrium']


def tiny_spec(**extra):  # noqa: ANN003, ANN201
    data = {'name': 'tiny',
            'platforms': [{'name': 'kin', 'samples': 1, 'seed': 4, 'tolerances': {
                'base_joint_mm': 3.0, 'top_joint_mm': 3.0, 'encoder_offset_mm': 1.0}}],
            'scenarios': ['heave_300mm'], 'feedforward_models': ['enhanced'],
            'compensation': [False], 'controllers': ['nominal', 'calibrated'],
            'set': RUN_SET, 'record_rate_hz': 100,
            'calibration': {'set': CALIBRATION_SET}}
    data.update(extra)
    return data


@pytest.fixture(scope='module')
def client():  # noqa: ANN201
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.mark.parametrize('change, message', [
    ({'scenarios': ['nope']}, "'nope' is not one of"),
    ({'feedforward_models': ['magic']},
     "'magic' is not one of " + ', '.join(FEEDFORWARD_MODELS)),
    ({'compensation': ['maybe']}, "'maybe' is not one of off, on"),
    ({'controllers': ['tuned']}, "'tuned' is not one of nominal, calibrated"),
    ({'bogus': 1}, "unknown key 'bogus'"),
    ({'platforms': [{'name': 'a', 'worst_case_mm': 5.3, 'nominal': True}]},
     'exactly one of tolerances, worst_case_mm or nominal'),
    ({'platforms': [{'name': 'a', 'tolerances': {'joint_mm': 1.0}}]}, "joint_mm: unknown key"),
    ({'platforms': [{'name': 'a b', 'nominal': True}]}, 'must be a folder name'),
    ({'set': ['plant']}, 'expected NODE.PARAM=VALUE'),
])
def test_bad_specs_are_refused_by_name(change: dict, message: str) -> None:
    with pytest.raises(StudyError, match=message):
        study_spec_from_dict(tiny_spec(**change))


def test_study_reproduces_direct_runs_and_resumes(client, tmp_path: Path,  # noqa: ANN001
                                                  capsys: pytest.CaptureFixture) -> None:
    spec = study_spec_from_dict(tiny_spec())
    out = tmp_path / 'study'
    first = run_study(spec, out, client=client)
    assert not first.failures
    assert (first.computed_runs, first.computed_calibrations) == (2, 1)
    sample = out / 'platforms' / 'kin' / '000'
    for ctrl in ('nominal', 'calibrated'):
        args = ['run', 'heave_300mm', '--engine', 'inprocess', '--plant-params',
                str(sample / 'asbuilt.yaml'), '--feedforward-model', 'enhanced',
                '--compensation', 'off', '--record-rate-hz', '100', '--out',
                str(tmp_path / f'direct-{ctrl}'), *set_args(RUN_SET)]
        if ctrl == 'calibrated':
            args += ['--controller-params', str(sample / 'calibrated.yaml')]
        assert cli.main(args) == 0
        direct = json.loads((tmp_path / f'direct-{ctrl}' / 'metrics.json').read_text())
        direct.pop('bag'), direct.pop('figures')
        stored = json.loads((out / 'runs' / 'kin' / '000' / 'heave_300mm'
                             / f'enhanced_comp-off_ctrl-{ctrl}.json').read_text())
        assert stored['metrics'] == direct, ctrl
    capsys.readouterr()
    rows = json.loads((out / 'results.json').read_text())
    assert [r['controller'] for r in rows] == ['nominal', 'calibrated']
    nominal, calibrated = rows
    assert nominal['coupled_translation_percent'] > 10 * calibrated['coupled_translation_percent']
    assert calibrated['calibration_max_joint_error_mm'] < 1.0
    assert nominal['seed'] == 4 and nominal['static_offset_translation_mm'] > 1.0
    with open(out / 'results.csv', newline='') as f:
        table = list(csv.DictReader(f))
    assert len(table) == 2 and float(table[0]['rms_error']) == pytest.approx(nominal['rms_error'])
    assert '| kin | heave_300mm | enhanced | off | calibrated | 1 |' in (out / 'summary.md'
                                                                     ).read_text()
    assert (out / 'fig_heave_300mm.png').stat().st_size > 10_000
    # resumable: nothing to do, then only the deleted run
    again = run_study(spec, out, client=client)
    assert (again.computed_runs, again.resumed_runs, again.computed_calibrations,
            again.resumed_calibrations) == (0, 2, 0, 1)
    assert again.rows == first.rows
    (out / 'runs' / 'kin' / '000' / 'heave_300mm' / 'enhanced_comp-off_ctrl-nominal.json'
     ).unlink()
    third = run_study(spec, out, client=client)
    assert (third.computed_runs, third.resumed_runs, third.computed_calibrations) == (1, 1, 0)

    def timeless(rows: list) -> list:
        return [{k: v for k, v in r.items() if k != 'wall_s'} for r in rows]
    assert timeless(third.rows) == timeless(first.rows)


def test_cli_on_an_existing_cluster_updates_readme(client, tmp_path: Path,  # noqa: ANN001
                                                   capsys: pytest.CaptureFixture) -> None:
    import yaml

    spec = tiny_spec(controllers=['nominal'], compensation=['off', 'on'],
                     platforms=[{'name': 'wc', 'worst_case_mm': 5.3}])
    (tmp_path / 'spec.yaml').write_text(yaml.safe_dump(spec))
    readme = tmp_path / 'README.md'
    readme.write_text(f'# x\n\n## Results\n\n{ROBUSTNESS_BEGIN}\nOLD SECTION\n'
                      f'{ROBUSTNESS_END}\n\nend\n')
    code = cli.main(['study', str(tmp_path / 'spec.yaml'), '--out', str(tmp_path / 'out'),
                     '--scheduler', client.scheduler.address, '--update-docs',
                     str(tmp_path / 'docs'), '--update-readme', str(readme)])
    assert code == 0, capsys.readouterr().err
    text = readme.read_text()
    assert 'OLD SECTION' not in text and text.endswith('\nend\n')
    assert '| wc | nominal | on |' in text and '](docs/fig_heave_300mm.png)' in text
    assert (tmp_path / 'docs' / 'fig_heave_300mm.png').is_file()
    rows = json.loads((tmp_path / 'out' / 'results.json').read_text())
    # the worst case under the short heave: ~2.4 % coupled surge (docs/MODEL.md: 2.51 %)
    assert all(1.5 < r['coupled_x_percent'] < 3.0 for r in rows)
