"""Analysis numbers on synthetic bags against their closed-form values (see conftest.py)."""
from __future__ import annotations

import csv
import json
import math
import subprocess

import numpy as np
import pytest

from synth_bags import (AMP_M, ERR_M, N, NEUTRAL_M, ROLL_AMP_RAD, ROLL_PER_HEAVE_RAD,
                        SAT_STEPS, SURGE_RATIO, SWAY_M_PER_DEG)
from stewart_sim.analysis import figures as F
from stewart_sim.analysis import load as L
from stewart_sim.analysis import metrics as A
from stewart_sim.analysis import report as R


def test_topic_names_match_stewart_control() -> None:
    from stewart_ros import topics as T

    assert L.TOPIC_DEMAND == T.TOPIC_DEMAND
    assert L.TOPIC_TRUE_MOTION == T.TOPIC_TRUE_MOTION
    assert L.TOPIC_CURRENTS == T.TOPIC_CURRENTS
    assert L.TOPIC_LEG_STATE == T.TOPIC_LEG_STATE
    assert L.TOPIC_PLANT_STATUS == T.TOPIC_PLANT_STATUS
    assert L.TOPIC_CONTROLLER_STATUS == T.TOPIC_CONTROLLER_STATUS


def test_load_run_reads_and_dedupes(synth_bag) -> None:
    run = L.load_run(synth_bag())
    assert run.neutral_height_m == NEUTRAL_M  # from the bag's custom_data
    # the LegState re-published at k = 10 (same header stamp) is counted once
    assert len(run.demand) == len(run.true) == len(run.currents) == len(run.legs) == N
    k = 500
    np.testing.assert_allclose(run.demand.pose[k, 2], AMP_M, atol=1e-12)  # heave from z_p0
    np.testing.assert_allclose(run.true.pose[k, 3], ROLL_PER_HEAVE_RAD * AMP_M, atol=1e-12)


def test_tracking_error_closed_form(synth_bag) -> None:
    m = A.compute_metrics(L.load_run(synth_bag()))
    z = m['tracking']['z']
    assert z['unit'] == 'm'
    np.testing.assert_allclose(z['rms_error'], ERR_M / math.sqrt(2), rtol=1e-9)
    np.testing.assert_allclose(z['max_abs_error'], ERR_M, rtol=1e-9)
    np.testing.assert_allclose(z['rms_error_mm'], 1e3 * ERR_M / math.sqrt(2), rtol=1e-9)
    # x error is the coupling itself: 2 % of the raised cosine; RMS of a raised cosine of
    # amplitude B over whole periods = B sqrt(3/8).
    np.testing.assert_allclose(m['tracking']['x']['rms_error'],
                               SURGE_RATIO * AMP_M * math.sqrt(3 / 8), rtol=1e-9)
    np.testing.assert_allclose(m['tracking']['roll']['max_abs_error_deg'], 0.1, rtol=1e-9)
    assert m['tracking']['y']['max_abs_error'] < 1e-12


def test_coupling_percent_heave(synth_bag) -> None:
    m = A.compute_metrics(L.load_run(synth_bag()))
    assert m['demanded_dofs'] == ['z'] and m['main_dof'] == 'z'
    np.testing.assert_allclose(m['amplitudes']['z']['value'], AMP_M, rtol=1e-12)
    x = m['coupling']['x']
    np.testing.assert_allclose(x['percent'], 100 * SURGE_RATIO, rtol=1e-9)
    assert x['reference_dof'] == 'z' and 'per_main' not in x
    roll = m['coupling']['roll']
    assert roll['percent'] is None  # no angular DOF demanded: no same-kind reference
    np.testing.assert_allclose(roll['per_main'], 0.1 / (AMP_M * 1e3), rtol=1e-9)
    assert roll['per_main_unit'] == 'deg/mm'
    assert 'z' not in m['coupling']


def test_coupling_roll_sway_mm_per_deg(synth_bag) -> None:
    m = A.compute_metrics(L.load_run(synth_bag(kind='roll')))
    assert m['demanded_dofs'] == ['roll'] and m['main_dof'] == 'roll'
    np.testing.assert_allclose(m['amplitudes']['roll']['value'], ROLL_AMP_RAD, rtol=1e-12)
    y = m['coupling']['y']
    np.testing.assert_allclose(y['per_main'], SWAY_M_PER_DEG * 1e3, rtol=1e-9)  # 2 mm/deg
    assert y['per_main_unit'] == 'mm/deg' and y['percent'] is None
    np.testing.assert_allclose(m['tracking']['roll']['max_abs_error'], 0.0, atol=1e-12)


def test_currents_forces_and_events(synth_bag) -> None:
    m = A.compute_metrics(L.load_run(synth_bag()))
    for i in range(6):
        leg = m['legs'][f'leg_{i + 1}']
        np.testing.assert_allclose(leg['feedforward_rms_a'], (i + 1) / math.sqrt(2), rtol=1e-9)
        np.testing.assert_allclose(leg['feedback_rms_a'], 0.5, rtol=1e-12)
        # total = ff + 0.5: RMS^2 = ff_rms^2 + 0.25 (the sine averages to 0 over whole periods)
        np.testing.assert_allclose(leg['total_rms_a'], math.sqrt((i + 1) ** 2 / 2 + 0.25),
                                   rtol=1e-9)
        np.testing.assert_allclose(leg['peak_total_a'], (i + 1) + 0.5, rtol=1e-9)
        np.testing.assert_allclose(leg['peak_force_n'], 1000 + 100 * (i + 1), rtol=1e-12)
        np.testing.assert_allclose(leg['peak_demanded_force_n'], 10.0 * (i + 1))
    assert m['legs']['leg_1']['saturation_events'] == 2
    assert m['legs']['leg_1']['saturated_steps'] == len(SAT_STEPS)
    assert m['legs']['leg_2']['saturation_events'] == 0
    assert m['saturation'] == {'steps': len(SAT_STEPS), 'events': 2,
                               'first_time_s': pytest.approx(100 * 0.002)}
    assert m['watchdog']['trips'] == 2
    assert m['watchdog']['event_times_s'] == [pytest.approx(1.0), pytest.approx(1.6)]
    assert m['watchdog']['safe_state_samples'] == 2
    assert m['controller']['saturation_events'] == 2
    assert m['feedforward_models'] == ['rigid']
    np.testing.assert_allclose(m['duration_s'], (N - 1) * 0.002, rtol=1e-12)


def test_align_interpolates_when_stamps_differ() -> None:
    a_ns = np.arange(0, 1000, 10, dtype=np.int64)
    b_ns = a_ns + 5
    a = np.column_stack([a_ns * 1.0])
    b = np.column_stack([b_ns * 2.0])
    t, xa, xb = A.align(a_ns, a, b_ns, b)
    assert t[0] == 10 and t[-1] == 990  # inside b's span only
    np.testing.assert_allclose(xb[:, 0], 2.0 * t)  # linear signal: interpolation is exact


def test_json_csv_table_outputs(synth_bag, tmp_path) -> None:
    bag = synth_bag()
    metrics = A.compute_metrics(L.load_run(bag))
    jpath = A.write_json(metrics, tmp_path / 'out' / 'm.json')
    cpath = A.write_csv(metrics, tmp_path / 'out' / 'm.csv')
    loaded = json.loads(jpath.read_text())
    assert loaded['coupling']['x']['percent'] == pytest.approx(2.0)
    rows = list(csv.DictReader(cpath.open()))
    row = next(r for r in rows if r['section'] == 'coupling' and r['item'] == 'x'
               and r['metric'] == 'percent')
    assert float(row['value']) == pytest.approx(2.0) and row['unit'] == '%'
    table = A.format_table(metrics)
    assert 'z' in table and 'leg_6' in table and 'watchdog trips: 2' in table


def test_figures_are_written(synth_bag, tmp_path) -> None:
    run = L.load_run(synth_bag())
    paths = F.write_figures(run, tmp_path / 'figs')
    assert [p.name for p in paths] == ['fig_a_pose.png', 'fig_b_velocity.png',
                                       'fig_c_leg_forces.png', 'fig_d_currents.png']
    for p in paths:
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and p.stat().st_size > 10_000


def test_figures_drawn_in_two_processes_are_the_same_files(synth_bag, tmp_path) -> None:
    run = L.load_run(synth_bag())
    one = F.write_figures(run, tmp_path / 'one')
    two = F.write_figures(run, tmp_path / 'two', processes=2)
    assert [p.name for p in two] == [p.name for p in one]
    for a, b in zip(one, two):
        assert a.read_bytes() == b.read_bytes(), a.name


def _failing_in_child(monkeypatch, fail) -> None:  # noqa: ANN001
    """Make figure (b)'s builder call ``fail()`` in a forked child, and draw in this process."""
    import os

    parent = os.getpid()
    name, build = F._RUN_FIGURES[1]

    def build_b(plt, run):  # noqa: ANN001, ANN202
        if os.getpid() != parent:
            fail()
        return build(plt, run)

    monkeypatch.setattr(F, '_RUN_FIGURES', (F._RUN_FIGURES[0], (name, build_b),
                                            *F._RUN_FIGURES[2:]))


@pytest.mark.parametrize('how', ['raises', 'hangs'])
def test_figures_a_child_did_not_draw_are_drawn_here(synth_bag, tmp_path, monkeypatch,
                                                     capfd, how) -> None:  # noqa: ANN001
    """A figure process that fails or hangs loses no figure: this process draws its share."""
    import time

    def fail() -> None:
        if how == 'raises':
            raise RuntimeError('figure process failed on purpose')
        time.sleep(60)

    run = L.load_run(synth_bag())
    reference = F.write_figures(run, tmp_path / 'reference')
    _failing_in_child(monkeypatch, fail)
    monkeypatch.setattr(F, 'FIGURE_CHILD_TIMEOUT_S', 2.0)
    paths = F.write_figures(run, tmp_path / 'figs', processes=2)
    for a, b in zip(reference, paths):
        assert a.read_bytes() == b.read_bytes(), a.name
    if how == 'raises':
        assert 'figure process failed on purpose' in capfd.readouterr().err


def test_compare_figure(synth_bag, tmp_path) -> None:
    bags = [synth_bag('a'), synth_bag('b', perturb=0.3)]
    out = F.compare_figure(bags, ['rigid', 'enhanced'], tmp_path / 'cmp' / 'compare.png')
    assert out.read_bytes()[:4] == b'\x89PNG'
    with pytest.raises(ValueError, match='labels'):
        F.compare_figure(bags, ['one'], tmp_path / 'x.png')


def test_regression_identical_bags_pass(synth_bag) -> None:
    report = A.compare_bags(synth_bag('a'), synth_bag('b'), tolerance=0.0)
    assert report.passed, report.format()
    names = {(d.topic, d.field) for d in report.diffs}
    assert ('/legs/currents', 'total_a[2]') in names
    assert ('/platform/true_motion', 'pose.position.x') in names


def test_regression_detects_difference_and_tolerance(synth_bag) -> None:
    a, b = synth_bag('a'), synth_bag('b', perturb=1e-6)
    failed = A.compare_bags(a, b, tolerance=1e-9)
    assert not failed.passed
    bad = [d for d in failed.diffs if not d.passed]
    assert [(d.topic, d.field) for d in bad] == [('/legs/currents', 'total_a[2]')]
    assert bad[0].max_abs_diff == pytest.approx(1e-6, rel=1e-6)
    assert A.compare_bags(a, b, tolerance=1e-5).passed
    per_field = A.compare_bags(a, b, tolerance=1e-9,
                               field_tolerances={'/legs/currents/total_a': 1e-5})
    assert per_field.passed


def test_regression_missing_topic_fails(synth_bag, tmp_path) -> None:
    from stewart_sim.bags import BagWriter, read_messages

    a = synth_bag('a')
    partial = tmp_path / 'partial'
    with BagWriter(partial) as w:
        for m in read_messages(a, raw=True):
            if m.topic == '/plant/status':
                continue
            if not w.has_topic(m.topic):
                w.add_topic(m.topic, m.msgtype)
            w.write(m.topic, m.log_time_ns, m.raw)
    report = A.compare_bags(a, partial)
    assert not report.passed and report.only_in_a == ['/plant/status']


def test_cli_main(synth_bag, tmp_path, capsys) -> None:
    bag = synth_bag('a')
    code = R.main([str(bag), '--json', str(tmp_path / 'm.json'), '--csv',
                   str(tmp_path / 'm.csv'), '--figures', str(tmp_path / 'f')])
    assert code == 0
    assert json.loads((tmp_path / 'm.json').read_text())['main_dof'] == 'z'
    assert (tmp_path / 'f' / 'fig_d_currents.png').exists()
    assert 'RMS error' in capsys.readouterr().out
    other = synth_bag('b', perturb=1e-3)
    assert R.main([str(bag), '--quiet', '--compare', str(other)]) == 1
    assert R.main([str(bag), '--quiet', '--compare', str(other), '--tolerance', '1e-2']) == 0
    assert R.main([str(tmp_path / 'nope'), '--quiet']) == 2


def test_analyse_executable(synth_bag, tmp_path) -> None:
    from stewart_sim.engines.procs import resolve_executable

    exe = resolve_executable('stewart_sim', 'analyse')
    out = subprocess.run([str(exe), str(synth_bag()), '--json', str(tmp_path / 'm.json')],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads((tmp_path / 'm.json').read_text())['coupling']['x']['percent'] == \
        pytest.approx(2.0)


def test_write_report(synth_bag, tmp_path) -> None:
    m = R.write_report(synth_bag(), tmp_path / 'run')
    assert (tmp_path / 'run' / 'metrics.json').exists()
    assert (tmp_path / 'run' / 'metrics.csv').exists()
    assert len(m['figures']) == 4


def test_table_columns_never_run_together(synth_bag) -> None:
    """Fixed-width columns hold any value: every cell stays a separate word."""
    metrics = A.compute_metrics(L.load_run(synth_bag()))
    extremes = [5.131e-08, -1.2345678e+300, 1e-300, float('nan'), None, 123456789.0]
    for k, e in enumerate(metrics['tracking'].values()):
        u = 'deg' if e['unit'] == 'rad' else 'mm'
        e[f'rms_error_{u}'] = extremes[k % len(extremes)]
        e[f'max_abs_error_{u}'] = extremes[(k + 1) % len(extremes)]
    for k, e in enumerate(metrics['legs'].values()):
        for n, key in enumerate(('feedforward_rms_a', 'feedback_rms_a', 'total_rms_a',
                                 'peak_total_a', 'peak_force_n')):
            e[key] = extremes[(k + n) % len(extremes)]
    lines = A.format_table(metrics).splitlines()
    track = lines[lines.index(next(x for x in lines if x.startswith('DOF'))) + 1:][:6]
    assert [x.split()[0] for x in track] == list(L.DOF_NAMES)
    assert all(len(x.split()) == 4 for x in track), track
    legs = [x for x in lines if x.startswith('leg_')]
    assert len(legs) == 6 and all(len(x.split()) == 7 for x in legs), legs
    header = next(x for x in lines if x.startswith('leg '))
    for row in legs:          # right-aligned under their headers: the same line length
        assert len(row) == len(header.rstrip())


def test_plant_safe_state_mode_is_the_message_constant() -> None:
    from stewart_interfaces.msg import PlantStatus
    assert A.PLANT_MODE_SAFE_STATE == PlantStatus.MODE_SAFE_STATE


def test_compare_figure_styles(synth_bag, tmp_path, monkeypatch) -> None:
    """One colour per model, one line style per compensation setting, feedback on a log axis."""
    assert len(set(F.MODEL_COLORS.values())) == len(F.MODEL_COLORS)
    assert len({s[0] for s in F.COMPENSATION_STYLES.values()}) == 2
    figures = []
    plt = F._plt()

    class Recorder:
        def __getattr__(self, name):
            return getattr(plt, name)

        def close(self, fig):
            figures.append(fig)
    monkeypatch.setattr(F, '_plt', lambda: Recorder())
    bags = [synth_bag('a'), synth_bag('b', perturb=0.3)]
    F.compare_figure(bags, ['off', 'on'], tmp_path / 'c.png', compensated=[False, True])
    ax_pose, ax_err, ax_coup, ax_cur = figures[0].axes
    styles = [(ln.get_color(), ln.get_linestyle()) for ln in ax_err.get_lines()]
    assert styles[0][1] == '-' and styles[1][1] == '--'
    model = F._run_model(L.load_run(bags[0]))
    assert styles[0][0] == F.MODEL_COLORS[model]
    assert ax_cur.get_yscale() == 'log' and 'feedback' in ax_cur.get_ylabel()
    with pytest.raises(ValueError, match='compensation flags'):
        F.compare_figure(bags, ['a', 'b'], tmp_path / 'x.png', compensated=[True])


# ------------------------------------------------------------- figures that say what they show

def test_moving_rms_against_the_definition() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(400) * 1e-3
    x = rng.normal(size=(400, 2))
    got = F.moving_rms(t, x, 0.05)
    for k in (0, 10, 49, 50, 51, 399):
        window = x[max(0, k - 49):k + 1]           # the samples within the trailing 50 ms
        np.testing.assert_allclose(got[k], np.sqrt((window ** 2).mean(axis=0)), rtol=1e-12)
    # a constant's moving RMS is its magnitude, a sine's settles at amplitude / sqrt(2)
    np.testing.assert_allclose(F.moving_rms(t, np.full(400, -2.0), 0.05), 2.0, rtol=1e-12)
    s = F.moving_rms(t, np.sin(2 * np.pi * 100 * t), 0.05)
    np.testing.assert_allclose(s[100:], 1 / math.sqrt(2), rtol=2e-2)


def test_near_zero_label_only_below_the_floor() -> None:
    label = F.near_zero_label(np.array([1e-7, -3.1e-7]), 1e-2, 'coupled rotation', 'deg')
    assert label == 'coupled rotation, max 3.1e-07 deg (axis fixed at ±0.01 deg)'
    assert F.near_zero_label(np.array([0.0, 0.02]), 1e-2, 'rotation', 'deg') is None
    assert 'max 0 mm' in F.near_zero_label(np.zeros(0), 1e-2, 'translation', 'mm')


def test_caption_from_the_bag_metadata(tmp_path) -> None:
    from synth_bags import write_synthetic_bag

    from stewart_sim.bags import BagWriter

    bag = write_synthetic_bag(tmp_path / 'plain')
    scenario, subtitle = F.run_caption(L.load_run(bag))
    assert scenario == 'plain' and 'feedforward ?' in subtitle and 'engine ?' in subtitle
    meta = {'stewart/neutral_height_m': '1.0', 'stewart/scenario': 'heave_300mm',
            'stewart/feedforward_model': 'exact', 'stewart/coupling_compensation': 'true',
            'stewart/plant_params': '/tmp/x/asbuilt.yaml',
            'stewart/controller_params': 'package://stewart_model/config/platform.yaml',
            'stewart/plant_params_sha256': 'a', 'stewart/controller_params_sha256': 'b',
            'stewart/engine': 'dds'}
    with BagWriter(tmp_path / 'meta', custom_data=meta):
        pass
    run = L.load_run(bag)
    run.path = tmp_path / 'meta'
    scenario, subtitle = F.run_caption(run)
    assert scenario == 'heave_300mm'
    assert subtitle.startswith('feedforward exact, compensation on; plant asbuilt.yaml, '
                               'controller platform.yaml; engine dds; recorded 20')
    assert 'feedforward' not in F.run_caption(run, settings=False)[1]


def test_run_figures_have_error_panels_titles_and_near_zero_axes(synth_bag, monkeypatch
                                                                ) -> None:
    figures = []
    plt = F._plt()

    class Recorder:
        def __getattr__(self, name):
            return getattr(plt, name)

        def close(self, fig):
            figures.append(fig)
    monkeypatch.setattr(F, '_plt', lambda: Recorder())
    run = L.load_run(synth_bag())
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        F.write_figures(run, tmp)
    pose, _, _, currents = figures
    ax_t, ax_te, ax_r, ax_re = pose.axes
    assert [a.get_ylabel() for a in pose.axes] == ['translation (mm)', 'error (mm)',
                                                   'rotation (deg)', 'error (deg)']
    assert pose.texts[0].get_text().startswith('Pose of the platform centre')
    assert all(a.get_xlabel() or a is not pose.axes[-1] for a in pose.axes)
    # the synthetic heave: y is never excited, z error ERR_M -> 1 mm-scale error panel
    z_err = ax_te.get_lines()[2].get_ydata()
    np.testing.assert_allclose(np.abs(z_err).max(), 1e3 * ERR_M, rtol=1e-6)
    assert not ax_t.texts                     # a real motion is autoscaled, not labelled
    assert 'feedback current' in currents.axes[2].get_ylabel() and 'RMS over 50 ms' in \
        currents.axes[2].get_ylabel()
    fb = currents.axes[2].get_lines()[0].get_ydata()
    assert (fb >= 0).all()                    # an RMS, not the signed current


def test_near_zero_rotation_panel_is_fixed_and_labelled(synth_bag, monkeypatch) -> None:
    """A heave whose rotations are numerical noise: the rotation panel says so."""
    figures = []
    plt = F._plt()

    class Recorder:
        def __getattr__(self, name):
            return getattr(plt, name)

        def close(self, fig):
            figures.append(fig)
    monkeypatch.setattr(F, '_plt', lambda: Recorder())
    run = L.load_run(synth_bag())
    run.true.pose[:, 3:] = 3e-9 * np.sin(np.arange(len(run.true))[:, None] * 0.1)
    run.demand.pose[:, 3:] = 0.0
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        F.write_figures(run, tmp)
    ax_r = figures[0].axes[2]
    assert ax_r.get_ylim() == (-F.NEAR_ZERO_MOTION, F.NEAR_ZERO_MOTION)
    assert ax_r.texts[0].get_text().startswith('coupled rotation, max 1.7e-07 deg')
