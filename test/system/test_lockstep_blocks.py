"""Lockstep runs hand the recorder and the controller their messages in blocks: the same bag.

The orchestrator's lockstep runs feed the recorder each producer's recorded messages in blocks
(``/recorder/feed``) and send the trajectory's demands to the controller a tick's block at a
time (``/platform/demand_blocks``), so a step's own deliveries are the plant's LegState and the
controller's currents (stewart_ros.blocks; docs/PERFORMANCE.md). What the run spec wires, what
a user may turn off, what it refuses; and a DDS run with both off writes the bag of the
in-process engine as the default DDS run does (test_engines.py).
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from stewart_ros.topics import DEFAULT_RECORDED_TOPICS, SUITE_TOPICS
from stewart_sim.bags import compare_bags_exact
from stewart_sim.engines.procs import resolve_executable, ros_environment
from stewart_sim.engines.scenario import ScenarioError, build_run_spec

OFF = ['recorder.fed_topics=[]', 'trajectory.demand_blocks=false']


def _sections(**options) -> dict:
    return build_run_spec('heave_300mm', engine='dds', **options).sections


def test_lockstep_runs_feed_the_recorder_and_send_the_demands_in_blocks():
    s = _sections()
    assert sorted(s['recorder']['fed_topics']) == sorted(DEFAULT_RECORDED_TOPICS)
    for node in ('plant', 'controller', 'trajectory'):
        assert s[node]['record_feed_topics'] == [
            t for t in DEFAULT_RECORDED_TOPICS if SUITE_TOPICS[t].publisher == node]
        gates = s[node]['wait_for_subscribers']
        assert '/recorder/feed=recorder' in gates
        assert not any('recorder' in g for g in gates if not g.startswith('/recorder/feed'))
    assert s['trajectory']['demand_blocks'] is s['controller']['demand_blocks'] is True
    assert s['trajectory']['wait_for_subscribers'][:2] == [
        '/platform/demand=0', '/platform/demand_blocks=controller']
    assert s['plant']['wait_for_subscribers'][:2] == ['/legs/state=controller',
                                                      '/clock=trajectory']


def test_realtime_runs_take_every_message_on_its_topic():
    s = _sections(realtime=True)
    assert 'fed_topics' not in s['recorder'] and 'demand_blocks' not in s['controller']
    assert '/legs/state=controller+recorder' in s['plant']['wait_for_subscribers']
    assert '/platform/demand=controller+recorder' in s['trajectory']['wait_for_subscribers']
    with pytest.raises(ScenarioError, match='fed in blocks in lockstep runs only'):
        _sections(realtime=True, overrides=['recorder.fed_topics=["/legs/state"]'])


def test_a_user_turns_them_off_and_half_a_choice_follows_or_is_refused():
    s = _sections(overrides=OFF)
    assert s['recorder']['fed_topics'] == [] and s['plant']['record_feed_topics'] == []
    assert s['controller']['demand_blocks'] is False          # follows the trajectory's
    assert '/platform/demand=controller+recorder' in s['trajectory']['wait_for_subscribers']
    assert '/legs/state=controller+recorder' in s['plant']['wait_for_subscribers']
    s = _sections(overrides=['recorder.fed_topics=["/legs/state"]'])
    assert s['plant']['record_feed_topics'] == ['/legs/state']
    assert s['controller']['record_feed_topics'] == []
    assert '/legs/currents=plant+recorder' in s['controller']['wait_for_subscribers']
    with pytest.raises(ScenarioError, match='demand_blocks=True but controller.demand_blocks'
                                            '=False'):
        _sections(overrides=['trajectory.demand_blocks=true', 'controller.demand_blocks=false'])
    with pytest.raises(ScenarioError, match='fed_topics: /clock not a recorded topic'):
        _sections(overrides=['recorder.fed_topics=["/clock"]'])


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_dds_run_without_blocks_writes_the_in_process_bag(tmp_path: Path) -> None:
    exe = str(resolve_executable('stewart_sim', 'stewart-sim'))
    for engine, extra in (('dds', [a for o in OFF for a in ('--set', o)]), ('inprocess', [])):
        out = subprocess.run([exe, 'run', 'heave_300mm', '--engine', engine, '--no-analysis',
                              '--out', str(tmp_path / engine), *extra], env=ros_environment(),
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    diff = compare_bags_exact(tmp_path / 'dds' / 'bag', tmp_path / 'inprocess' / 'bag')
    assert diff.identical, diff
