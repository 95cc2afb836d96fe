"""Namespaces (issue #23, item 3): which names move with ``__ns`` and which stay absolute."""
from __future__ import annotations

import pytest

from stewart_ros import names
from stewart_ros.names import (ABSOLUTE_NAMES, endpoint_name, in_namespace,
                               normalize_namespace)
from stewart_ros.topics import SUITE_TOPICS
from stewart_sim.engines.dds import namespace_args


def _suite_names() -> list[str]:
    return [getattr(names, n) for n in names.__all__ if n.startswith(('TOPIC_', 'SERVICE_'))]


def test_every_suite_name_is_absolute_and_relative_at_its_endpoint_but_diagnostics() -> None:
    for name in _suite_names():
        assert name.startswith('/'), name
        if name in ABSOLUTE_NAMES:
            assert endpoint_name(name) == name
        else:
            assert endpoint_name(name) == name[1:], name
    assert endpoint_name(names.TOPIC_DIAGNOSTICS) == '/diagnostics'
    assert endpoint_name(names.TOPIC_CLOCK) == 'clock'     # a lockstep clock per platform
    assert set(SUITE_TOPICS) <= set(_suite_names())


def test_a_foreign_topic_is_left_as_named() -> None:
    assert endpoint_name('/tf') == '/tf'
    assert endpoint_name('/my/topic') == '/my/topic'


@pytest.mark.parametrize('given, expected', [('', '/'), ('/', '/'), ('platform_a', '/platform_a'),
                                             ('/platform_a/', '/platform_a'),
                                             ('/lab/rig_2', '/lab/rig_2')])
def test_normalize_namespace(given: str, expected: str) -> None:
    assert normalize_namespace(given) == expected


@pytest.mark.parametrize('bad', ['/9lives', '/a b', '/a//b', '/a-b'])
def test_normalize_namespace_refuses_what_ros_refuses(bad: str) -> None:
    with pytest.raises(ValueError, match='namespace'):
        normalize_namespace(bad)


def test_in_namespace_resolves_as_rcl_does() -> None:
    assert in_namespace('/legs/state', '/platform_a') == '/platform_a/legs/state'
    assert in_namespace('/legs/state', '/') == '/legs/state'
    assert in_namespace('/diagnostics', '/platform_a') == '/diagnostics'
    assert in_namespace('/plant/reset', 'lab/rig') == '/lab/rig/plant/reset'


def test_rcl_resolves_the_endpoint_names_in_the_namespace() -> None:
    from rclpy.expand_topic_name import expand_topic_name

    for name in _suite_names():
        assert expand_topic_name(endpoint_name(name), 'plant', '/platform_a') == in_namespace(
            name, '/platform_a')
        assert expand_topic_name(endpoint_name(name), 'plant', '/') == name


def test_namespace_args_of_the_dds_engine() -> None:
    assert namespace_args('/') == []
    assert namespace_args('platform_a') == ['--ros-args', '-r', '__ns:=/platform_a']


def test_a_companion_stands_for_its_node_and_nothing_else_does() -> None:
    assert names.companion_name('plant') == '_plant_lockstep'
    for node in ('plant', 'controller', 'a_b'):
        assert names.role_of(names.companion_name(node)) == node
        assert names.role_of(node) == node
    for other in ('_lockstep', '__lockstep', '_plant', 'plant_lockstep', '_plant_lockstepx', ''):
        assert names.role_of(other) == other
