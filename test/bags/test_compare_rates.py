"""``analyse --compare`` of bags recorded at different rates (issue #23, measured item 10).

A default run records at 1 kHz, the reference bags at 100 Hz (``--record-rate-hz 100``): the
comparison decimates the finer bag as the recorder would have at the coarser rate, and says so,
instead of failing on the stamps only one bag has.
"""
from __future__ import annotations

from pathlib import Path

import stewart_sim.analysis.metrics as A
import stewart_sim.analysis.report as R

STATUS = ('/plant/status', '/controller/status')


def _recorded_at(src: Path, out: Path, rate_hz: float, start_ns: int = 0) -> Path:
    """Copy ``src`` as the recorder records at ``rate_hz`` (from ``start_ns``; not the status)."""
    from stewart_sim.bags import BagWriter, RateLimiter, read_messages

    limiters: dict[str, RateLimiter] = {}
    with BagWriter(out) as w:
        for m in read_messages(src, raw=True):
            if not w.has_topic(m.topic):
                w.add_topic(m.topic, m.msgtype)
            if m.topic in STATUS:
                w.write(m.topic, m.log_time_ns, m.raw)
            elif m.log_time_ns >= start_ns and limiters.setdefault(
                    m.topic, RateLimiter(rate_hz)).accept(m.log_time_ns):
                w.write(m.topic, m.log_time_ns, m.raw)
    return out


def test_a_finer_recording_is_compared_as_recorded_at_the_coarser_rate(synth_bag,
                                                                       tmp_path) -> None:
    fine = synth_bag('a')                                       # 500 Hz
    coarse = _recorded_at(fine, tmp_path / 'coarse', 50.0)
    report = A.compare_bags(fine, coarse, tolerance=0.0)
    assert report.passed, report.format()
    assert report.notes == ['A was recorded at 500 Hz, the other bag at 50 Hz '
                            '(--record-rate-hz): A compared as recorded at 50 Hz']
    assert 'note: A was recorded at 500 Hz' in report.format(only_failures=True)
    assert next(d for d in report.diffs if d.topic == '/legs/currents').matched == 100
    assert A.compare_bags(coarse, fine, tolerance=0.0).passed          # either order
    # Without the matching, the stamps only the fine bag has fail the comparison (as before).
    strict = A.compare_bags(fine, coarse, tolerance=0.0, match_rates=False)
    assert not strict.passed and not strict.notes


def test_bags_at_one_rate_are_compared_as_recorded(synth_bag) -> None:
    report = A.compare_bags(synth_bag('a'), synth_bag('b'), tolerance=0.0)
    assert report.passed and not report.notes
    assert A.recording_rates({'/t': {0: 1, 10: 1, 20: 1}}, {'/t': {0: 1, 10: 1}}) is None


def test_decimation_does_not_hide_a_difference_at_a_common_stamp(synth_bag, tmp_path) -> None:
    coarse = _recorded_at(synth_bag('a'), tmp_path / 'coarse', 50.0)
    perturbed = synth_bag('b', perturb=1e-3)                # leg 3 current at k = 400 (kept)
    report = A.compare_bags(perturbed, coarse, tolerance=1e-9)
    assert not report.passed
    assert [d.field for d in report.diffs if not d.passed] == ['total_a[2]']


def test_stamps_that_do_not_line_up_say_which_option_makes_them_comparable(
        synth_bag, tmp_path) -> None:
    fine = synth_bag('a')
    shifted = _recorded_at(fine, tmp_path / 'shifted', 50.0, start_ns=10_000_000)
    coarse = _recorded_at(fine, tmp_path / 'coarse', 25.0)
    report = A.compare_bags(shifted, coarse)
    assert not report.passed
    assert any('record both bags at one rate' in n and '--record-rate-hz 25' in n
               for n in report.notes), report.notes


def test_cli_compares_a_finer_run_with_a_coarser_reference(synth_bag, tmp_path,
                                                           capsys) -> None:
    fine = synth_bag('a')
    coarse = _recorded_at(fine, tmp_path / 'coarse', 50.0)
    assert R.main([str(fine), '--quiet', '--compare', str(coarse)]) == 0
    out = capsys.readouterr().out
    assert 'regression: PASS' in out and 'compared as recorded at 50 Hz' in out
    assert R.main([str(fine), '--quiet', '--compare', str(coarse), '--no-match-rates']) == 1
