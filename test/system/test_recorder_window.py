"""The lockstep recorder window a run spec gives the plant, and when it gives none.

A lockstep plant holds step k until the recorder has acknowledged step k - window; the recorder
acknowledges only the per-step and monitor streams it records. A run recording statuses only
used to get the window anyway, and its plant waited at step 0 until the stall abort (found
measuring a run without the loop topics recorded, 2026-12-24); a user's
``--set plant.recorder_window_steps=...`` was overwritten.
"""
from __future__ import annotations

import pytest

from stewart_ros.names import RECORDER_WINDOW_STEPS
from stewart_ros.topics import (DEFAULT_RECORDED_TOPICS, LOOP_TOPICS, STATUS_TOPICS,
                                TOPIC_JOINT_STATES, acknowledged_streams)
from stewart_sim.engines.scenario import ScenarioError, build_run_spec


def _window(**options) -> int:
    return build_run_spec('heave_300mm', engine='dds', **options).sections['plant'][
        'recorder_window_steps']


def test_a_run_recording_its_streams_holds_the_plant_within_the_window():
    assert _window() == RECORDER_WINDOW_STEPS
    assert _window(record_topics=[TOPIC_JOINT_STATES, *STATUS_TOPICS]) == RECORDER_WINDOW_STEPS


def test_a_run_recording_statuses_only_gets_no_window():
    assert _window(record_topics=list(STATUS_TOPICS)) == 0
    assert _window(overrides=[f'recorder.topics={list(STATUS_TOPICS)}']) == 0


def test_the_users_window_stands_and_an_impossible_one_is_refused_by_name():
    assert _window(overrides=['plant.recorder_window_steps=20']) == 20
    assert _window(overrides=['plant.recorder_window_steps=0']) == 0
    with pytest.raises(ScenarioError, match='recorder_window_steps=20.*never acknowledges'):
        _window(record_topics=list(STATUS_TOPICS), overrides=['plant.recorder_window_steps=20'])


def test_realtime_runs_get_no_window():
    spec = build_run_spec('heave_300mm', engine='dds', realtime=True)
    assert spec.sections['plant'].get('recorder_window_steps', 0) == 0


def test_the_acknowledged_streams_are_the_stamped_step_and_monitor_topics():
    streams = acknowledged_streams(DEFAULT_RECORDED_TOPICS)
    assert set(LOOP_TOPICS) <= set(streams)
    assert not set(STATUS_TOPICS) & set(streams)
    assert acknowledged_streams(['/some/foreign_topic', *STATUS_TOPICS]) == ()
