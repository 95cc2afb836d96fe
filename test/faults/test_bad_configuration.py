"""Bad configuration as users give it: one line, a non-zero exit code, no traceback.

Bad configuration, as users give it: every node process and the command line answer with
one line and a non-zero exit code, never a traceback; an integer for a double works (issue #13,
defects 3 and 5, and the domain rule of defect 4).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from stewart_sim.engines.procs import resolve_executable, start_node

TIMEOUT_S = 120.0


def run_node_process(package: str, exe: str, params: list[str], env: dict[str, str]):
    args = [str(resolve_executable(package, exe)), '--ros-args']
    for p in params:
        args += ['-p', p]
    return subprocess.run(args, env=env, capture_output=True, text=True, timeout=TIMEOUT_S,
                          stdin=subprocess.DEVNULL)


CASES = [
    ('stewart_sim', 'plant', ['rate_hz:=-5'], 'rate_hz'),
    ('stewart_sim', 'plant', ['watchdog_timeout_s:=-1'], 'watchdog_timeout_s'),
    ('stewart_sim', 'plant', ['timing_mode:=fast'], 'timing_mode'),
    ('stewart_sim', 'plant', ['initial_pose:=[0.0,1.0]'], 'initial_pose'),
    ('stewart_sim', 'plant', ['initial_pose:=[0.0,0.0,0.9,0.0,0.0,0.0]'], 'stroke'),
    ('stewart_sim', 'plant', ['params_file:=/nonexistent/platform.yaml'], 'platform.yaml'),
    ('stewart_sim', 'plant', ['safe_action:=brake'], 'safe_action'),
    ('stewart_sim', 'plant', ['wait_for_subscribers:=[legs]'], 'wait_for_subscribers'),
    ('stewart_control', 'controller', ['feedforward_model:=magic'], 'feedforward_model'),
    ('stewart_control', 'controller', ['control_rate_hz:=-1.0'], 'control_rate_hz'),
    ('stewart_control', 'controller', ['kp_a_per_m:=nan'], 'kp_a_per_m'),
    ('stewart_control', 'controller', ['stale_demand_action:=panic'], 'stale_demand_action'),
    ('stewart_sim', 'trajectory', ['profile:=loop_the_loop'], 'profile'),
    ('stewart_sim', 'trajectory', ['profile:=waypoints'], 'waypoint_file'),
    ('stewart_sim', 'trajectory', ['profile:=waypoints', 'waypoint_file:=/nonexistent.csv'],
     'nonexistent'),
    ('stewart_sim', 'trajectory', ['velocity_limits:=[1.0]'], 'velocity_limits'),
    ('stewart_sim', 'recorder', ['topics:=[relative/topic]'], 'topics'),
    ('stewart_sim', 'recorder', ['output:=/'], 'output'),
    ('stewart_sim', 'replay', ['bag:=/nonexistent_bag'], 'bag'),
    ('stewart_sim', 'replay', ['bag:=/tmp'], 'bag'),
]


@pytest.mark.graph
@pytest.mark.parametrize('package, exe, params, named', CASES,
                         ids=[f'{c[1]}:{" ".join(c[2])}' for c in CASES])
def test_bad_parameter_is_one_line_and_exit_code_2(graph_env, package, exe, params,
                                                   named) -> None:
    proc = run_node_process(package, exe, params, graph_env)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert 'Traceback' not in proc.stderr + proc.stdout
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and 'invalid configuration' in lines[0] and named in lines[0], lines


@pytest.mark.graph
def test_an_integer_for_a_double_parameter_is_taken(graph_env, tmp_path: Path) -> None:
    """An integer for a double parameter is taken (``-p cycles:=2``).

    ``-p cycles:=2`` reaches rclpy as an INTEGER for a DOUBLE parameter: the node takes it
    (it used to exit with "expecting type DOUBLE").
    """
    log = tmp_path / 'trajectory.log'
    proc = start_node('stewart_sim', 'trajectory', [
        '--ros-args', '-p', 'profile:=roll_13deg', '-p', 'cycles:=2', '-p', 'frequency_hz:=1',
        '-p', 'amplitude_rad:=0', '-p', 'start_delay_s:=0'], env=graph_env, log_path=log)
    import time

    try:
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline and 'accepted' not in log.read_text():
            assert proc.poll() is None, log.read_text()
            time.sleep(0.2)
        assert 'accepted' in log.read_text(), log.read_text()
    finally:
        code = proc.stop()
    assert code == 0, log.read_text()


def stewart_sim(*args: str, env: dict[str, str], timeout: float = 600.0):
    return subprocess.run([sys.executable, '-m', 'stewart_sim.cli.main', *args], env=env,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.mark.parametrize('item, expected', [
    ('plant.rate_hz=[1,2', "is not a valid value"),
    ('plant.rate_hz=fast', 'rate_hz'),
    ('plant.rate_hz', 'expected NODE.PARAM=VALUE'),
    ('wheels.count=4', 'expected NODE.PARAM=VALUE'),
    ('plant.no_such_parameter=1', 'no_such_parameter'),
    ('verdict.max_saturated_steps=-1', 'max_saturated_steps'),
    ('verdict.colour=red', 'colour'),
])
def test_malformed_set_is_one_line_exit_code_2(graph_env, tmp_path: Path, item: str,
                                               expected: str) -> None:
    proc = stewart_sim('run', 'heave_300mm', '--out', str(tmp_path / 'run'), '--no-analysis',
                       '--set', item, env=graph_env, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr   # a bad command line (README)
    assert 'Traceback' not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and expected in lines[0], lines
    assert not (tmp_path / 'run' / 'bag').exists()        # refused before anything started


@pytest.mark.graph
@pytest.mark.slow
def test_documented_set_example_with_an_integer_runs_on_the_dds_engine(graph_env,
                                                                       tmp_path: Path) -> None:
    """Run the documented ``--set trajectory.cycles=2`` example on the DDS engine.

    ``stewart-sim run roll_13deg --set trajectory.cycles=2`` (the documented example, an
    integer for a double) through the node processes; smaller amplitude and a faster roll keep
    it short.
    """
    out = tmp_path / 'cycles'
    proc = stewart_sim('run', 'roll_13deg', '--out', str(out), '--no-analysis',
                       '--set', 'trajectory.cycles=2', '--set', 'trajectory.frequency_hz=0.5',
                       '--set', 'trajectory.amplitude_rad=0.1',
                       '--set', 'trajectory.start_delay_s=0.1',
                       '--set', 'trajectory.final_hold_s=0.1', env=graph_env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    import yaml

    run = yaml.safe_load((out / 'run.yaml').read_text())
    assert run['parameters']['trajectory']['cycles'] == 2.0
    assert run['end_time_s'] == pytest.approx(0.1 + 4.0 + 0.1 + 0.5)


def test_domain_rule(monkeypatch) -> None:
    """Check the domain rule: --domain-id, a user-exported ROS_DOMAIN_ID, a free one.

    --domain-id wins; else a ROS_DOMAIN_ID the user exported; tools/env.sh's default (marked
    by STEWART_ENV_DOMAIN_ID) is not a choice: a free domain is taken.
    """
    from stewart_sim.engines.dds import choose_domain

    monkeypatch.setenv('ROS_DOMAIN_ID', '17')
    monkeypatch.delenv('STEWART_ENV_DOMAIN_ID', raising=False)
    assert choose_domain(42)[0] == 42
    assert choose_domain(None)[0] == 17
    monkeypatch.setenv('STEWART_ENV_DOMAIN_ID', '17')
    domain, hold = choose_domain(None)
    assert hold is not None and 0 <= domain <= 232
    monkeypatch.delenv('ROS_DOMAIN_ID')
    domain, hold2 = choose_domain(None)
    assert hold2 is not None
    del hold, hold2


def test_domain_rule_is_documented_where_users_look() -> None:
    root = Path(__file__).resolve().parents[2]
    readme = (root / 'README.md').read_text()
    assert '--domain-id' in readme and 'ROS_DOMAIN_ID' in readme
    from stewart_sim.cli.main import build_parser

    text = build_parser()._subparsers._group_actions[0].choices['run'].format_help()
    assert '--domain-id' in text and 'ROS_DOMAIN_ID' in text
    assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'
