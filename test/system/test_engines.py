"""Lockstep is a function of its inputs, and both engines write the same bag.

* For both paper scenarios the DDS engine (plant, controller, trajectory, recorder as node
  processes, started as ``ros2 run`` does) and the in-process engine write bags that are equal
  message for message: the same topics, types and QoS metadata, and per topic the same
  sequence of log times and CDR bytes (``bag_io.compare_bags_exact``; only the
  ``stewart/engine`` custom datum says which engine made it). The DDS nodes step their plain
  steps compiled (``compiled_hops``, checked to have done so); for the heave the nodes' Python
  path (``compiled_hops=false``) writes the same bag too.
* A DDS lockstep run with two CPU hogs on this two-core machine, with first the controller and
  then the trajectory frozen (SIGSTOP) for 3 s mid-run, writes the same bag as an undisturbed
  run, and the orchestrator names the late node while it waits.
* A stall longer than ``--stall-abort`` ends the run with an error naming the late node.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from stewart_ros.cpus import allowed_cpus
from stewart_sim.bags import bag_custom_data, compare_bags_exact
from stewart_sim.engines.procs import resolve_executable, ros_environment

def stewart_sim(args: list[str], timeout_s: float = 1500) -> subprocess.CompletedProcess:
    exe = resolve_executable('stewart_sim', 'stewart-sim')
    return subprocess.run([str(exe), *args], env=ros_environment(), capture_output=True,
                          text=True, timeout=timeout_s)


def _children(pid: int) -> list[int]:
    """Every descendant process of ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / 'stat').read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(')', 1)[1].split()[1])
    out, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        out += kids
        frontier += kids
    return out


def _node_pid(orchestrator: int, executable: str) -> int:
    for pid in _children(orchestrator):
        try:
            cmd = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if any(part.endswith(f'/{executable}'.encode()) for part in cmd):
            return pid
    raise AssertionError(f'no {executable} process under {orchestrator}')


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(1800)
@pytest.mark.parametrize('scenario', ['heave_300mm', 'roll_13deg'])
def test_dds_and_inprocess_engines_write_identical_bags(scenario: str, tmp_path: Path) -> None:
    runs = {'dds': ['--engine', 'dds'], 'inprocess': ['--engine', 'inprocess']}
    if scenario == 'heave_300mm':
        # The nodes' Python path, every step through the adapters: the hops' reference; and
        # every node on any CPU (the DDS engine pins the loop to one: stewart_ros.cpus).
        runs['python_path'] = ['--engine', 'dds', '--set', 'plant.compiled_hops=false',
                               '--set', 'controller.compiled_hops=false',
                               *[a for n in ('plant', 'controller', 'trajectory', 'recorder')
                                 for a in ('--set', f'{n}.cpu_affinity=[]')]]
    for name, extra in runs.items():
        out = stewart_sim(['run', scenario, *extra, '--out', str(tmp_path / name),
                           '--no-analysis'])
        assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    for name in runs:
        if name != 'inprocess':
            diff = compare_bags_exact(tmp_path / name / 'bag', tmp_path / 'inprocess' / 'bag')
            assert diff.identical, (name, diff)
            assert diff.topics['/legs/currents'] == diff.topics['/legs/state'] > 1000
    assert bag_custom_data(tmp_path / 'dds' / 'bag')['stewart/engine'] == 'dds'
    assert bag_custom_data(tmp_path / 'inprocess' / 'bag')['stewart/engine'] == 'inprocess'
    _assert_hopped(tmp_path / 'dds' / 'run.yaml', diff.topics['/legs/state'])
    _assert_placed(tmp_path / 'dds' / 'logs', pinned=len(allowed_cpus()) > 1)
    if 'python_path' in runs:
        _assert_placed(tmp_path / 'python_path' / 'logs', pinned=False)
    if 'python_path' in runs:
        assert not _counters(tmp_path / 'python_path' / 'run.yaml')['plant'].get(
            'compiled_steps')


def _counters(run_yaml: Path) -> dict:
    import yaml

    return yaml.safe_load(run_yaml.read_text())['counters']


def _assert_hopped(run_yaml: Path, steps: int) -> None:
    """Check that the nodes stepped (nearly) every step compiled: the bag is the hops'.

    The plant's first command and the controller's first step go through the adapters (the
    plant starts running, the controller has no step before), and any step with an event.
    """
    counters = _counters(run_yaml)
    for node in ('plant', 'controller'):
        assert counters[node]['compiled_steps'] >= 0.99 * steps, (node, counters)


def _assert_placed(logs: Path, pinned: bool) -> None:
    """Check where the nodes said their threads run: the loop on one CPU, the rest on others."""
    said = {}
    for node in ('plant', 'controller', 'trajectory', 'recorder'):
        text = (logs / f'{node}.log').read_text()
        m = re.search(r'threads on CPU ([0-9, ]+) \(cpu_affinity\)', text)
        said[node] = m.group(1) if m else None
    if not pinned:
        assert set(said.values()) == {None}, said
        return
    assert said['plant'] == said['controller'] is not None, said
    loop = {int(c) for c in said['plant'].split(',')}
    for node in ('trajectory', 'recorder'):
        assert said[node] is not None and not loop & {int(c) for c in said[node].split(',')}, \
            said


def _progress(lines: list[str]) -> list[float]:
    """Return the simulated times of the progress lines ('... t = 1.23 / 8.00 s ...')."""
    out = []
    for line in lines:
        if ' t = ' in line and '%)' in line:
            out.append(float(line.split(' t = ')[1].split(' /')[0]))
    return out


def _hog() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', 'while True: pass'])


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_lockstep_bag_is_the_same_under_load_and_frozen_peers(tmp_path: Path) -> None:
    # The full heave (8 s simulated): long enough for two 3 s freezes at any speed.
    reference = stewart_sim(['run', 'heave_300mm', '--engine', 'inprocess', '--out',
                             str(tmp_path / 'quiet'), '--no-analysis'])
    assert reference.returncode == 0, reference.stderr[-3000:]
    exe = resolve_executable('stewart_sim', 'stewart-sim')
    hogs = [_hog(), _hog()]
    lines: list[str] = []
    proc = subprocess.Popen([str(exe), 'run', 'heave_300mm', '--out', str(tmp_path / 'loaded'),
                             '--no-analysis'], env=ros_environment(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, '')),
                              daemon=True)
    reader.start()
    frozen: list[str] = []
    try:
        for victim in ('controller', 'trajectory'):
            # Wait until the run is under way (progress lines, every 2 s, name the sim time).
            deadline = time.monotonic() + 600
            while len([t for t in _progress(lines) if t > 0.3]) < len(frozen) + 1:
                assert proc.poll() is None, ''.join(lines)[-3000:]
                assert time.monotonic() < deadline, 'no progress'
                time.sleep(0.05)
            pid = _node_pid(proc.pid, victim)
            os.kill(pid, signal.SIGSTOP)
            time.sleep(3.0)
            os.kill(pid, signal.SIGCONT)
            frozen.append(victim)
        assert proc.wait(timeout=900) == 0, ''.join(lines)[-3000:]
    finally:
        for h in hogs:
            h.kill()
        if proc.poll() is None:
            proc.kill()
        reader.join(timeout=5)
    text = ''.join(lines)
    assert frozen == ['controller', 'trajectory']
    assert 'late node: controller' in text and 'late node: trajectory' in text, text[-3000:]
    diff = compare_bags_exact(tmp_path / 'quiet' / 'bag', tmp_path / 'loaded' / 'bag')
    assert diff.identical, diff


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_stall_beyond_stall_abort_ends_the_run_naming_the_late_node(tmp_path: Path) -> None:
    exe = resolve_executable('stewart_sim', 'stewart-sim')
    # A final hold of 120 s: the run must still be stepping when its first progress line
    # comes (the loop on one CPU ran the plain heave's 8 s in 1.2 s, before any line).
    proc = subprocess.Popen([str(exe), 'run', 'heave_300mm', '--out', str(tmp_path / 'run'),
                             '--no-analysis', '--stall-abort', '3',
                             '--set', 'trajectory.final_hold_s=120'],
                            env=ros_environment(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, '')),
                              daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 300
        while not any(t > 0.3 for t in _progress(lines)):
            assert proc.poll() is None and time.monotonic() < deadline, ''.join(lines)[-3000:]
            time.sleep(0.05)
        pid = _node_pid(proc.pid, 'controller')
        os.kill(pid, signal.SIGSTOP)
        try:
            code = proc.wait(timeout=120)
        finally:
            try:
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass                     # the orchestrator stopped it when it ended the run
    finally:
        if proc.poll() is None:
            proc.kill()
        reader.join(timeout=5)
    text = ''.join(lines)
    assert code == 1, text[-3000:]
    assert 'lockstep stalled' in text and 'late node: controller' in text, text[-3000:]
    assert 'stops rather than continue with different data' in text
