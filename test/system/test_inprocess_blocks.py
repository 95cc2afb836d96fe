"""The in-process engine's block path writes the message path's bag, message for message.

The block path (``stewart_sim.engines.block``) steps plain steps compiled and writes their
messages a block at a time; every other step goes through the adapters. Each case runs both
paths on one scenario and compares the bags with ``compare_bags_exact``: the paper's
scenarios as run (compensation, monitor topics), and runs made to have what the block path
must hand to the adapters: saturated legs appearing and going, demands the controller
rejects (beyond its stroke margin), the drive's soft limits, the calibration scenario's noisy
pose tracker. Runs the block path refuses (sensor noise) take the message path and say why.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from stewart_sim.bags import compare_bags_exact
from stewart_sim.engines.inprocess import InProcessEngine
from stewart_sim.engines.scenario import build_run_spec


def _both(tmp_path: Path, scenario: str, end_s: float, overrides: list[str] = (),
          **options) -> tuple:
    results = {}
    for path in ('messages', 'auto'):        # auto: the block path unless it refuses the run
        spec = build_run_spec(scenario, engine='inprocess', overrides=overrides, **options)
        for node in ('plant', 'controller', 'trajectory'):   # a shorter run of the scenario
            spec.sections[node]['end_time_s'] = end_s
        results[path] = InProcessEngine(spec).run(tmp_path / path, path=path)
    results['block'] = results.pop('auto')
    diff = compare_bags_exact(tmp_path / 'messages', tmp_path / 'auto')
    return results, diff


@pytest.mark.parametrize('scenario, options', [
    ('heave_300mm', {}),
    ('roll_13deg', {'compensation': True}),
    ('roll_13deg', {'compensation': True, 'feedforward_model': 'exact'}),
])
def test_block_path_writes_the_message_paths_bag(tmp_path, scenario, options):
    results, diff = _both(tmp_path, scenario, 2.5, **options)
    assert diff.identical, diff
    assert results['block'].path == 'block', results['block'].path_reason
    assert results['block'].messages == results['messages'].messages
    assert diff.topics['/legs/currents'] == 2501


def test_block_path_hands_events_to_the_adapters(tmp_path):
    # A stiff PID saturates legs now and then (a status on each change) and drives the legs
    # into the drive's soft limits; a wide stroke margin makes the controller reject the
    # demands near the heave's peak (events, held demands).
    overrides = ['controller.kp_a_per_m=1000000', 'controller.demand_stroke_margin_m=0.15']
    results, diff = _both(tmp_path, 'heave_300mm', 3.0, overrides)
    assert diff.identical, diff
    assert results['block'].path == 'block'
    texts = [t for _, _, t in results['block'].log]
    assert texts == [t for _, _, t in results['messages'].log]
    assert any('holding the last valid demand' in t for t in texts), texts[:5]
    # The drive's soft limits act (braking toward a stroke end, or holding within the
    # margin: the plant adapter's two wordings, issue #25 item 5).
    assert any('drive braking leg' in t or 'soft stroke limit acting' in t
               for t in texts), texts[:5]
    periodic = 3000 // 100 + 1
    assert diff.topics['/controller/status'] > periodic + 5     # statuses of events


@pytest.mark.parametrize('overrides, samples', [
    ([], 251),                                  # the scenario's 100 Hz: every 10 steps
    (['plant.tracker_rate_hz=30', 'plant.seed=11'], 76),   # every 33: across segment ends
])
def test_block_path_records_the_tracker_as_the_message_path(tmp_path, overrides, samples):
    """The calibration scenario's noisy tracker on the block path: the same bytes.

    Its generator draws once per sample in step order on both paths, so every measurement
    (noise included) is the message path's.
    """
    results, diff = _both(tmp_path, 'calibration', 2.5, overrides)
    assert diff.identical, diff
    assert results['block'].path == 'block', results['block'].path_reason
    assert diff.topics['/tracker/pose'] == samples
    assert results['block'].messages == results['messages'].messages


@pytest.mark.parametrize('options, why', [
    ({'overrides': ['plant.length_noise_m=1e-6']}, 'sensor noise'),
])
def test_runs_the_block_path_cannot_match_take_the_message_path(tmp_path, options, why):
    overrides = options.pop('overrides', [])
    results, diff = _both(tmp_path, 'heave_300mm', 0.3, overrides, **options)
    assert diff.identical, diff
    assert results['block'].path == 'messages' and why in results['block'].path_reason


def _short_spec(scenario: str, end_s: float):
    spec = build_run_spec(scenario, engine='inprocess')
    for node in ('plant', 'controller', 'trajectory'):
        spec.sections[node]['end_time_s'] = end_s
    return spec


def test_the_bag_written_in_its_thread_is_the_same_file(tmp_path):
    """The bag written in a thread of its own (bag_thread) and in the stepping thread: equal."""
    files = []
    for thread in (True, False):
        bag = tmp_path / f'thread_{thread}' / 'bag'
        result = InProcessEngine(_short_spec('heave_300mm', 2.5)).run(bag, bag_thread=thread)
        assert result.path == 'block'
        files.append(((bag / 'bag.mcap').read_bytes(), (bag / 'metadata.yaml').read_text()))
    assert files[0] == files[1]


@pytest.mark.parametrize('thread', [False, True])
def test_an_error_mid_run_keeps_what_was_recorded(tmp_path, monkeypatch, thread):
    """An exception after some segments: the bag is closed, nothing recorded is lost.

    It holds every message recorded before the exception, each topic a prefix of the whole
    run's.
    """
    from stewart_sim.bags import read_messages
    from stewart_sim.engines import block

    whole = tmp_path / 'whole'
    InProcessEngine(_short_spec('heave_300mm', 4.0)).run(whole)
    after = block.BlockLoop._after
    segments = []

    def failing(self, k, done):
        after(self, k, done)
        segments.append(k + done)
        if len(segments) == 2:
            raise RuntimeError('mid-run')

    monkeypatch.setattr(block.BlockLoop, '_after', failing)
    cut = tmp_path / 'cut'
    with pytest.raises(RuntimeError, match='mid-run'):
        InProcessEngine(_short_spec('heave_300mm', 4.0)).run(cut, bag_thread=thread)
    assert (cut / 'metadata.yaml').exists()
    for topic in ('/legs/currents', '/legs/state', '/platform/demand', '/controller/status'):
        got = [(m.log_time_ns, bytes(m.raw)) for m in read_messages(cut, [topic], raw=True)]
        ref = [(m.log_time_ns, bytes(m.raw)) for m in read_messages(whole, [topic], raw=True)]
        assert got == ref[:len(got)], topic
    currents = [m.log_time_ns for m in read_messages(cut, ['/legs/currents'], raw=True)]
    assert len(currents) == segments[-1]      # every command up to the failing segment's end
