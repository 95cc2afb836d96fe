"""The loopback rule and domain handling of every process the project starts."""
from __future__ import annotations

import pytest

from stewart_sim.engines.procs import ros_environment


def test_defaults_to_localhost_discovery() -> None:
    env = ros_environment({'PATH': '/bin'}, domain_id=17)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '17'


def test_respects_a_range_the_user_chose() -> None:
    env = ros_environment({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '5'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert env['ROS_DOMAIN_ID'] == '5'


def test_rejects_an_invalid_domain() -> None:
    with pytest.raises(ValueError, match='ROS_DOMAIN_ID must be in'):
        ros_environment({}, domain_id=300)


def test_this_session_is_on_loopback(graph_env: dict[str, str], ros_domain_id: int) -> None:
    assert graph_env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert graph_env['ROS_DOMAIN_ID'] == str(ros_domain_id)
    assert 1 <= ros_domain_id <= 100  # domain_coordinator's private range


def test_starts_with_the_suites_discovery_profile() -> None:
    from stewart_ros.discovery import PROFILE_PATH

    env = ros_environment({'PATH': '/bin'}, domain_id=17)
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(PROFILE_PATH)
    assert PROFILE_PATH.is_file()       # installed beside the module (package_data)


@pytest.mark.parametrize('name', ['FASTRTPS_DEFAULT_PROFILES_FILE',
                                  'FASTDDS_DEFAULT_PROFILES_FILE'])
@pytest.mark.parametrize('value', ['/home/me/my_profile.xml', ''])
def test_respects_a_profile_the_user_chose(name: str, value: str) -> None:
    env = ros_environment({name: value}, domain_id=17)
    assert env[name] == value
    assert {k for k in env if k.endswith('_DEFAULT_PROFILES_FILE')} == {name}


def _fast_dds_errors(profile: str, env: dict[str, str]) -> str:
    """Start a node with ``profile`` as Fast DDS's default profile; what Fast DDS complained of.

    (Fast DDS's log goes to stdout.)
    """
    import subprocess
    import sys

    probe = ('import rclpy; rclpy.init(); n = rclpy.create_node("profile_probe"); '
             'n.destroy_node(); rclpy.shutdown(); print("node up")')
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                         timeout=60, env={**env, 'FASTRTPS_DEFAULT_PROFILES_FILE': profile})
    assert 'node up' in out.stdout, out.stderr
    return '\n'.join(line for line in (out.stdout + out.stderr).splitlines() if 'Error' in line)


def test_fast_dds_loads_the_discovery_profile_without_complaint(graph_env, tmp_path) -> None:  # noqa: ANN001
    """Fast DDS parses the shipped profile; the same probe does see a broken one."""
    from stewart_ros.discovery import PROFILE_PATH

    assert _fast_dds_errors(str(PROFILE_PATH), graph_env) == ''
    broken = tmp_path / 'broken.xml'
    broken.write_text(PROFILE_PATH.read_text().replace('<count>30</count>',
                                                       '<count>thirty</count>'))
    assert 'XMLPARSER' in _fast_dds_errors(str(broken), graph_env)


def test_the_profile_runs_the_timed_events_thread_under_sched_batch(graph_env) -> None:  # noqa: ANN001
    """A node started with the shipped profile: its dds.ev thread is SCHED_BATCH, the rest not.

    Read from ``/proc/self/task/*/stat`` in the node's own process (field 41: the policy;
    SCHED_BATCH is 3): every other thread keeps the policy the process started with.
    """
    import subprocess
    import sys

    from stewart_ros.discovery import PROFILE_PATH

    probe = (
        'import glob, rclpy\n'
        'def policy(stat):\n'
        '    text = open(stat).read(); return text[text.rindex(")") + 2:].split()[38]\n'
        'print("started", policy("/proc/self/stat"))\n'
        'rclpy.init(); n = rclpy.create_node("sched_probe")\n'
        'for stat in glob.glob("/proc/self/task/*/stat"):\n'
        '    text = open(stat).read()\n'
        '    print(text[text.index("(") + 1:text.rindex(")")], policy(stat))\n'
        'n.destroy_node(); rclpy.shutdown()')
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                         timeout=60,
                         env={**graph_env, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(PROFILE_PATH)})
    rows = [line.rsplit(' ', 1) for line in out.stdout.splitlines()]
    assert rows and rows[0][0] == 'started', out.stderr
    started = rows[0][1]
    events = {policy for name, policy in rows[1:] if name.startswith('dds.ev')}
    others = {policy for name, policy in rows[1:] if not name.startswith('dds.ev')}
    assert events == {'3'}, f'timed-events thread policies {events}: {rows} {out.stderr}'
    assert others == {started}
