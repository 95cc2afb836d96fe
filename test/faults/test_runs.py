"""Whole runs under faults.

Whole runs under faults (issue #13, defects 2, 4 and 5): the run verdict and its exit code, two
runs on one ROS domain, SIGINT/SIGTERM to every node while it is busy, and no packet off the
loopback interface.

Every bound on wall time here is a hang guard, never a performance assertion.
"""
from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stewart_model import default_params_path
from stewart_sim.analysis import verdict
from stewart_sim.engines.procs import start_node

HERE = Path(__file__).resolve().parent
#: A 300 mm heave in 0.25 s (limits raised to allow it): beyond what the drives can do.
VIOLENT = ['--set', 'trajectory.rise_s=0.25', '--set', 'trajectory.hold_s=0.2',
           '--set', 'trajectory.final_hold_s=0.2', '--set', 'trajectory.start_delay_s=0.1',
           '--set', 'trajectory.acceleration_limits=[50.0,50.0,50.0,50.0,50.0,50.0]',
           '--set', 'trajectory.velocity_limits=[5.0,5.0,5.0,5.0,5.0,5.0]']
SHORT = ['--set', 'trajectory.rise_s=1.2', '--set', 'trajectory.hold_s=0.2',
         '--set', 'trajectory.final_hold_s=0.2', '--set', 'trajectory.start_delay_s=0.1']


def stewart_sim(*args: str, env: dict[str, str] | None = None, timeout: float = 900.0
                ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'stewart_sim.cli.main', *args], env=env,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def test_failed_verdict_is_exit_code_3_with_a_summary(tmp_path: Path) -> None:
    """A demand beyond the drives saturates the currents: the run finishes, not as asked."""
    out = tmp_path / 'sat'
    proc = stewart_sim('run', 'heave_300mm', '--engine', 'inprocess', '--out', str(out),
                       '--no-analysis', *VIOLENT)
    assert proc.returncode == verdict.EXIT_VERDICT_FAILED, proc.stdout[-2000:] + proc.stderr
    assert 'failed its verdict' in proc.stderr and 'saturated_steps' in proc.stderr
    assert 'Traceback' not in proc.stderr
    v = json.loads((out / 'verdict.json').read_text())
    assert not v['passed']
    assert [c['name'] for c in v['checks'] if not c['passed']] == ['saturated_steps']


def test_raised_bound_in_the_scenario_passes_the_same_run(tmp_path: Path) -> None:
    """The bounds are the scenario's: allowing the saturation makes the same run pass."""
    out = tmp_path / 'sat_ok'
    proc = stewart_sim('run', 'heave_300mm', '--engine', 'inprocess', '--out', str(out),
                       '--no-analysis', *VIOLENT, '--set', 'verdict.max_saturated_steps=100000')
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr


@pytest.mark.graph
@pytest.mark.slow
def test_realtime_run_exit_code_agrees_with_its_bag(graph_env, tmp_path: Path) -> None:
    """A realtime run's exit code agrees with its bag.

    ``--realtime`` on the node processes: exit 0 only when the bag (checked here
    independently of the run's own verdict) and the recorder's counts are within the bounds;
    otherwise exit 3 and the summary names each bound exceeded. Which one depends on the load
    of the machine; that the answer is honest does not.
    """
    out = tmp_path / 'rt'
    proc = stewart_sim('run', 'heave_300mm', '--realtime', '--out', str(out), '--no-analysis',
                       *SHORT, env=graph_env)
    assert proc.returncode in (0, verdict.EXIT_VERDICT_FAILED), proc.stdout[-3000:] + \
        proc.stderr[-3000:]
    assert 'Traceback' not in proc.stderr
    v = json.loads((out / 'verdict.json').read_text())
    names = {c['name'] for c in v['checks']}
    assert {'deadline_miss_fraction', 'dropped_messages', 'saturated_steps',
            'stroke_excess_m', 'watchdog_trips', 'fresh_command_fraction',
            'tracking_rms_m'} <= names          # the controller and the tracking judged too
    # The start gate (defect 2: the first command came at t = 1.54 s, the demand had been
    # rising since 0.5 s): the controller commands before the demand moves.
    from stewart_sim import bags as bag_io

    first_cmd = next(iter(bag_io.read_messages(out / 'bag', ['/legs/currents']))).log_time_ns
    demand = [(m.log_time_ns, m.msg.pose.position.z)
              for m in bag_io.read_messages(out / 'bag', ['/platform/demand'])]
    moving = next(t for t, z in demand if abs(z - demand[0][1]) > 1e-6)
    assert first_cmd < moving, (first_cmd, moving)
    facts = verdict.bag_facts(out / 'bag', default_params_path())
    limits = {'saturated_steps': 0, 'watchdog_trips': 0, 'stroke_excess_m': 0.0}
    bag_ok = all(facts[k] <= limits[k] for k in limits)
    if proc.returncode == 0:
        assert v['passed'] and bag_ok, v
    else:
        failed = [c['name'] for c in v['checks'] if not c['passed']]
        assert failed and all(name in proc.stderr for name in failed), proc.stderr
        print(f'realtime verdict failed on {failed} (load average {os.getloadavg()[0]:.1f})')


@pytest.mark.graph
@pytest.mark.slow
def test_two_runs_on_one_domain_stop_with_a_clear_message(graph_env, tmp_path: Path) -> None:
    """A second run on a busy domain stops with a clear message; the first runs on.

    The second run finds the first's publishers before it configures its managed nodes and
    stops; neither mixes data into the other's bag or runs into its timeout.
    """
    domain = str(int(graph_env['ROS_DOMAIN_ID']))
    # Long enough that the first still steps when the second looks (the loop on one CPU ran
    # up to 6400 steps/s here: 36 s simulated in 6 s).
    args = ['run', 'heave_300mm', '--no-analysis', '--domain-id', domain,
            '--set', 'trajectory.final_hold_s=60']
    first = subprocess.Popen([sys.executable, '-m', 'stewart_sim.cli.main', *args, '--out',
                              str(tmp_path / 'a')], env=graph_env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not (tmp_path / 'a' / 'bag').exists():
            assert first.poll() is None, first.communicate()
            time.sleep(0.5)
        time.sleep(3.0)                                 # the first run is stepping
        second = stewart_sim(*args, '--out', str(tmp_path / 'b'), '--timeout', '600',
                             env=graph_env, timeout=600)
        out_a, err_a = first.communicate(timeout=600)
    finally:
        if first.poll() is None:
            first.send_signal(signal.SIGINT)
            first.wait(60)
    assert second.returncode == 1, second.stdout[-2000:] + second.stderr[-2000:]
    assert ('publishers of' in second.stderr or 'servers of' in second.stderr) and \
        'ROS_DOMAIN_ID' in second.stderr, second.stderr
    assert 'Traceback' not in second.stderr
    # The second stops before it configures a node (its nodes publish nothing, and no
    # lifecycle request reaches the first run's nodes): the first run is not disturbed.
    assert first.returncode == 0, out_a[-2000:] + err_a[-2000:]
    assert 'Traceback' not in err_a


NODES = [('stewart_sim', 'plant'), ('stewart_control', 'controller'),
         ('stewart_sim', 'trajectory'), ('stewart_sim', 'recorder')]
#: What each node logs once constructed (then it is busy with the load driver's messages).
READY = {'plant': 'plant ready', 'controller': 'controller ready', 'trajectory': 'accepted',
         'recorder': 'Recording'}
STOPS_PER_NODE = 4          # per signal


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.parametrize('package, exe', NODES, ids=[n for _, n in NODES])
def test_every_node_exits_0_on_sigint_and_sigterm_while_busy(graph_env, tmp_path: Path,
                                                             package: str, exe: str) -> None:
    """Every node exits 0 on SIGINT and SIGTERM while busy.

    A load driver publishes every per-step topic at 1 kHz, so the node is inside a callback
    (often publishing) when the signal lands; each stop must be rc 0, without a traceback, and
    the recorder must have closed its bag. Stops land at random times, from construction on.
    """
    driver = subprocess.Popen([sys.executable, str(HERE / 'load_driver.py'), '1000'],
                              env=graph_env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    rng = random.Random(13)
    failures = []
    try:
        for k in range(2 * STOPS_PER_NODE):
            sig = signal.SIGINT if k % 2 == 0 else signal.SIGTERM
            params = ['--ros-args', '-p', 'timing_mode:=realtime'] if exe != 'recorder' else \
                ['--ros-args', '-p', f'output:={tmp_path / f"bag{k}"}']
            if exe != 'recorder':
                # No start gate: the load driver is no node's peer (the defaults name them),
                # and the node is to be publishing while busy.
                params += ['-p', 'wait_for_subscribers:=[]']
            log = tmp_path / f'{exe}{k}.log'
            proc = start_node(package, exe, params, env=graph_env, log_path=log, name=exe)
            # Half of the stops once the node said it is ready (busy), half at a random point
            # of its start-up.
            if k % 4 < 2:
                deadline = time.monotonic() + 120
                while time.monotonic() < deadline and READY[exe] not in log.read_text(
                        errors='replace') and proc.poll() is None:
                    time.sleep(0.05)
                time.sleep(rng.uniform(0.0, 0.5))
            else:
                time.sleep(rng.uniform(0.0, 3.0))
            proc.popen.send_signal(sig)
            try:
                code = proc.popen.wait(timeout=30)
            except subprocess.TimeoutExpired:
                code = 'hung'
                proc.popen.kill()
                proc.popen.wait(30)
            text = log.read_text(errors='replace')
            bag = tmp_path / f'bag{k}'
            if code != 0 or 'Traceback' in text:
                failures.append((k, sig.name, code, text[-1500:]))
            elif exe == 'recorder' and bag.exists() and not (bag / 'metadata.yaml').exists():
                failures.append((k, sig.name, 'bag not closed', text[-1500:]))
    finally:
        driver.send_signal(signal.SIGINT)
        try:
            driver.wait(30)
        except subprocess.TimeoutExpired:
            driver.kill()
    assert not failures, failures


@pytest.mark.graph
@pytest.mark.slow
def test_no_packet_leaves_loopback(graph_env, tmp_path: Path) -> None:
    """Capture on every non-loopback interface during a short run: no RTPS/DDS packet."""
    tcpdump = shutil.which('tcpdump')
    if tcpdump is None:
        pytest.skip('tcpdump is not installed on this machine (no capture tool); the rule is '
                    'enforced by ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in every process '
                    '(test_every_spawned_process_is_on_localhost)')
    ifaces = [p.name for p in Path('/sys/class/net').iterdir() if p.name != 'lo']
    caps = []
    for iface in ifaces:
        cap = subprocess.Popen([tcpdump, '-i', iface, '-n', '-q', '-w',
                                str(tmp_path / f'{iface}.pcap'), 'udp portrange 7400-7700'],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        caps.append((iface, cap))
    time.sleep(1.0)
    if any(c.poll() is not None for _, c in caps):
        for _, c in caps:
            c.kill()
        pytest.skip('tcpdump cannot capture here (no permission)')
    try:
        proc = stewart_sim('run', 'heave_300mm', '--out', str(tmp_path / 'run'),
                           '--no-analysis', *SHORT, env=graph_env)
        assert proc.returncode == 0, proc.stderr[-2000:]
    finally:
        for _, c in caps:
            c.send_signal(signal.SIGINT)
            c.wait(30)
    for iface, _ in caps:
        size = (tmp_path / f'{iface}.pcap').stat().st_size
        assert size <= 24, f'DDS packets on {iface}'       # a pcap header only


def test_every_spawned_process_is_on_localhost(monkeypatch) -> None:
    """Every spawned process is kept on localhost.

    What keeps DDS on loopback when no capture tool is present: every process the suite
    starts gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and an explicit domain.
    """
    from stewart_sim.engines.procs import ros_environment

    monkeypatch.delenv('ROS_AUTOMATIC_DISCOVERY_RANGE', raising=False)
    env = ros_environment(dict(os.environ), 57)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '57'
