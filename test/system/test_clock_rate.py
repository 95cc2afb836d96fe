"""The plant's ``/clock`` rate in lockstep runs: what the run spec sets, and the same bag.

A lockstep run's trajectory publishes its demands ``lookahead_steps`` ahead of each tick, so it
needs a tick only every ``lookahead_steps + 1`` steps; every tick it gets is a wake-up of its
process on the loop's two cores (docs/PERFORMANCE.md, *Lockstep over DDS: fewer deliveries per
step*). The spec asks the plant for 100 Hz at 1 kHz (Gazebo's default clock rate), fewer
when the look-ahead is shorter, and refuses a user's rate that would leave steps without a
demand (the loop would stall). What is recorded is the same whatever the rate, but /clock.
"""
from __future__ import annotations

import pytest

from stewart_ros.names import LOCKSTEP_CLOCK_EVERY_STEPS, TOPIC_CLOCK
from stewart_ros.topics import DEFAULT_RECORDED_TOPICS
from stewart_sim.bags import compare_bags_exact
from stewart_sim.bags.read import read_messages
from stewart_sim.engines.inprocess import InProcessEngine
from stewart_sim.engines.scenario import ScenarioError, build_run_spec
from stewart_sim.plant.adapter import PlantIOConfig


def _plant(**options) -> dict:
    return build_run_spec('heave_300mm', engine='dds', **options).sections['plant']


def test_lockstep_runs_tick_as_often_as_the_trajectory_needs():
    assert LOCKSTEP_CLOCK_EVERY_STEPS == 10
    assert _plant()['clock_rate_hz'] == 100.0
    # A shorter look-ahead: a tick every lookahead + 1 steps (every step with none).
    assert _plant(overrides=['trajectory.lookahead_steps=3'])['clock_rate_hz'] == 250.0
    assert _plant(overrides=['trajectory.lookahead_steps=0'])['clock_rate_hz'] == 1000.0
    assert _plant(overrides=['plant.rate_hz=500'])['clock_rate_hz'] == 50.0


def test_a_users_clock_rate_stands_unless_the_loop_would_wait_for_a_demand():
    assert _plant(overrides=['plant.clock_rate_hz=0'])['clock_rate_hz'] == 0   # every step
    assert _plant(overrides=['plant.clock_rate_hz=20'])['clock_rate_hz'] == 20  # every 50
    with pytest.raises(ScenarioError, match=r'clock_rate_hz=19.*every 53 steps.*'
                                            r'lookahead_steps=50.*>= 52'):
        _plant(overrides=['plant.clock_rate_hz=19'])
    with pytest.raises(ScenarioError, match='lookahead_steps=3'):
        _plant(overrides=['plant.clock_rate_hz=100', 'trajectory.lookahead_steps=3'])


def test_realtime_runs_keep_a_tick_every_step():
    # A realtime trajectory on sim time samples at each tick: no rate is set for it.
    assert 'clock_rate_hz' not in _plant(realtime=True)
    assert PlantIOConfig('realtime', 1, 1, 1).clock_every == 1


def _run(tmp_path, name: str, overrides: list[str], path: str = 'auto'):
    spec = build_run_spec('heave_300mm', engine='inprocess', overrides=overrides,
                          record_topics=[*DEFAULT_RECORDED_TOPICS, TOPIC_CLOCK])
    for node in ('plant', 'controller', 'trajectory'):
        spec.sections[node]['end_time_s'] = 1.0
    return InProcessEngine(spec).run(tmp_path / name, path=path)


@pytest.mark.parametrize('overrides, every', [
    ([], 10), (['plant.clock_rate_hz=0'], 1),
    (['plant.clock_rate_hz=250', 'trajectory.lookahead_steps=3'], 4)])
def test_the_ticks_are_on_the_steps_of_the_rate_on_both_paths(tmp_path, overrides, every):
    for path in ('messages', 'block'):
        _run(tmp_path, path, overrides, path)
    assert compare_bags_exact(tmp_path / 'messages', tmp_path / 'block').identical
    stamps = [m.log_time_ns for m in read_messages(tmp_path / 'block', [TOPIC_CLOCK], raw=True)]
    assert stamps == [k * 1_000_000 for k in range(0, 1001, every)]


def test_everything_recorded_but_clock_is_the_same_at_any_clock_rate(tmp_path):
    _run(tmp_path, 'every_step', ['plant.clock_rate_hz=0'], 'messages')
    _run(tmp_path, 'default', [], 'messages')
    diff = compare_bags_exact(tmp_path / 'every_step', tmp_path / 'default')
    assert [d for d in diff.differences if not d.startswith(TOPIC_CLOCK)] == [], diff
    assert diff.differences, 'the /clock topics should differ'
