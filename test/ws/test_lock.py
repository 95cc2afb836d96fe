"""The lock file pins exact versions and can only resolve ROS 2 Jazzy (never Kilted)."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _pins() -> dict[str, str]:
    text = (ROOT / 'requirements.lock').read_text()
    return dict(re.findall(r'^([A-Za-z0-9_.\-\[\]]+)==([^\s\\;]+)', text, flags=re.M))


def test_every_requirement_is_pinned_exactly_with_hashes() -> None:
    text = (ROOT / 'requirements.lock').read_text()
    reqs = [ln for ln in text.splitlines()
            if ln and not ln[0].isspace() and not ln.startswith('#')]
    assert reqs and all('==' in ln for ln in reqs), [ln for ln in reqs if '==' not in ln]
    assert text.count('--hash=sha256:') >= len(reqs)


def test_ros_wheels_are_jazzy() -> None:
    pins = _pins()
    assert pins['ros-rclpy'] == '7.1.6'
    assert pins['ros-rcl'] == '9.2.8'
    assert pins['ros-fastrtps'].startswith('2.14.')
    ros = {k: v for k, v in pins.items()
           if k.startswith('ros-') and not k.startswith('ros-jazzy-')}
    jazzy_meta = {k for k in pins if k.startswith('ros-jazzy-')}
    assert len(jazzy_meta) >= 15 and len(ros) >= 50


def test_installed_rclpy_is_the_locked_one() -> None:
    from importlib.metadata import version

    assert version('ros-rclpy') == _pins()['ros-rclpy']
