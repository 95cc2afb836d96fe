"""The command-line leaks of issue #25 (item 5), each injected.

A non-UTF-8, empty or ``1e300`` input file; a study whose ``set:`` entry a node refuses; a
negative ``--timeout`` and a zero ``--stall-abort``; ``bag recover`` on a complete bag; lockstep
wording in a realtime log; ``demo`` and the domain rule. (Ctrl-C of ``stewart-sim run`` is
the graph test at the end.)
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stewart_model import load_params
from stewart_model.asbuilt import load_tolerance_spec
from stewart_model.errors import ParameterError
from stewart_model.yamlfile import load_yaml_file
from stewart_sim.cli.main import EXIT_INTERRUPTED, main
from stewart_sim.study.spec import StudyError, load_study_spec

ROOT = Path(__file__).resolve().parents[2]
LOADERS = {'parameter file': load_params, 'tolerance spec': load_tolerance_spec,
           'study spec': load_study_spec}


@pytest.mark.parametrize('kind', list(LOADERS))
@pytest.mark.parametrize('content, words', [
    (b'distribution: normal\nbase_joint_mm: \xff\xfe 3.0\n', 'not UTF-8'),
    (b'', 'is empty'),
    (b'# only a comment\n\n', 'is empty'),
    (b'a: [1, 2\n', 'Could not parse')])
def test_every_input_file_goes_through_one_loader(tmp_path: Path, kind: str, content: bytes,
                                                  words: str) -> None:
    """Non-UTF-8 bytes were a traceback, an empty tolerance file a silent nominal platform."""
    path = tmp_path / 'input.yaml'
    path.write_bytes(content)
    with pytest.raises((ParameterError, StudyError)) as err:
        LOADERS[kind](path)
    assert words in str(err.value) and str(path) in str(err.value) and kind in str(err.value)


def test_numbers_are_read_as_numbers(tmp_path: Path) -> None:
    """``1e300`` (no dot) was a string to PyYAML's YAML 1.1 resolver."""
    path = tmp_path / 'numbers.yaml'
    path.write_text('a: 1e300\nb: -2E-3\nc: 3\nd: 1.5\ne: .inf\nf: x1e3\ng: 0x10\n')
    assert load_yaml_file(path) == {'a': 1e300, 'b': -2e-3, 'c': 3, 'd': 1.5,
                                    'e': float('inf'), 'f': 'x1e3', 'g': 16}
    assert isinstance(load_yaml_file(path)['c'], int)
    tol = tmp_path / 'tol.yaml'
    tol.write_text('base_joint_mm: 1e300\n')
    try:
        load_tolerance_spec(tol)
    except ParameterError as err:
        assert "'1e300'" not in str(err)          # judged as a number, not "got a string"


def test_perturb_with_a_bad_tolerance_file_is_one_line(tmp_path: Path, capsys) -> None:
    bad = tmp_path / 'tol.yaml'
    bad.write_bytes(b'base_joint_mm: \xff\n')
    for content in (b'base_joint_mm: \xff\n', b''):
        bad.write_bytes(content)
        code = main(['perturb', '--tolerances', str(bad), '--seed', '1', '-o',
                     str(tmp_path / 'out.yaml')])
        err = capsys.readouterr().err
        assert code == 1 and 'Traceback' not in err and str(bad) in err
        assert len(err.strip().splitlines()) == 1
        assert not (tmp_path / 'out.yaml').exists()


def test_study_refuses_a_bad_set_entry_before_any_cluster(tmp_path: Path, capsys) -> None:
    """A ``set:`` value a node refuses was found by a dask worker, after the cluster started."""
    spec = tmp_path / 'study.yaml'
    spec.write_text('tolerances: {base_joint_mm: 1.0}\nsamples: 1\nscenarios: [heave_300mm]\n'
                    'set: [plant.rate_hz=-5]\n')
    with pytest.raises(StudyError) as err:
        load_study_spec(spec)
    assert 'rate_hz' in str(err.value) and 'set' in str(err.value)
    spec.write_text('tolerances: {base_joint_mm: 1.0}\nsamples: 1\nscenarios: [heave_300mm]\n'
                    'set: [plant.no_such_parameter=1]\n')
    code = main(['study', str(spec), '--out', str(tmp_path / 'out')])
    err_text = capsys.readouterr().err
    assert code == 1 and 'no_such_parameter' in err_text
    assert 'dask' not in err_text.lower() and 'Traceback' not in err_text
    assert not (tmp_path / 'out').exists() or not any((tmp_path / 'out').iterdir())


@pytest.mark.parametrize('argv', [
    ['run', '--timeout', '-5'], ['run', '--timeout', '0'], ['run', '--stall-abort', '0'],
    ['run', '--timeout', 'nan'], ['sweep', '--timeout', '-1'], ['demo', '--timeout', '0'],
    ['run', '--domain-id', '300'], ['demo', '--domain-id', '-1']])
def test_numeric_options_are_checked_before_anything_starts(argv, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert argv[1] in err and 'Traceback' not in err


def test_bag_recover_on_a_complete_bag_exits_0_saying_so(tmp_path: Path, capsys) -> None:
    bag = tmp_path / 'bag'
    shutil.copytree(ROOT / 'bags' / 'heave_300mm', bag)
    before = sorted((p.name, p.stat().st_size) for p in bag.iterdir())
    assert main(['bag', 'recover', str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'complete' in out and 'nothing to recover' in out
    assert sorted((p.name, p.stat().st_size) for p in bag.iterdir()) == before


def test_demo_follows_the_domain_rule_of_run(monkeypatch, capsys) -> None:
    """``demo`` took a free domain whatever ROS_DOMAIN_ID or --domain-id said."""
    import stewart_sim.cli.main as cli

    seen = []

    class Fake:
        def __init__(self, env) -> None:
            seen.append(env['ROS_DOMAIN_ID'])

        def poll(self) -> int:
            return 0

        def stop(self) -> int:
            return 0

    monkeypatch.setattr(cli, 'start_node', lambda *a, env, **k: Fake(env))
    monkeypatch.delenv('STEWART_ENV_DOMAIN_ID', raising=False)
    monkeypatch.setenv('ROS_DOMAIN_ID', '193')
    assert main(['demo']) == 0
    assert main(['demo', '--domain-id', '194']) == 0
    assert seen == ['193', '193', '194', '194']
    assert 'ROS_DOMAIN_ID=194' in capsys.readouterr().out


def test_a_realtime_wait_is_not_called_a_lockstep_stall() -> None:
    """The realtime plant logged "lockstep stalled" while waiting for its first command."""
    from stewart_ros.lockstep import LockstepReporter

    lines = []

    class Logger:
        def warning(self, text: str) -> None:
            lines.append(text)

        info = warning

    class FakeNode:
        context = None

        def create_publisher(self, *a, **k):
            return type('P', (), {'publish': lambda self, m: None})()

        def create_timer(self, *a, **k):
            return None

        def get_logger(self):
            return Logger()

    for realtime in (True, False):
        r = LockstepReporter(FakeNode(), 'plant', ['/clock'], 0.01, realtime=realtime)
        r.waiting_for = '/legs/currents: the first command (controller)'
        r._on_timer()
        time.sleep(0.02)
        r._on_timer()
    assert len(lines) == 2
    assert 'lockstep' not in lines[0] and 'waiting for /legs/currents' in lines[0]
    assert 'lockstep stalled' in lines[1]


# ------------------------------------------------------------------------------------ Ctrl-C
def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (from /proc)."""
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f'/proc/{p}/task').glob('*'):
            try:
                kids = (task / 'children').read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                if k not in found:
                    found.add(k)
                    todo.append(k)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().split(')')[-1].split()[0]
    except OSError:
        return False
    return state != 'Z'


@pytest.mark.graph
@pytest.mark.slow
def test_ctrl_c_of_run_stops_the_nodes_closes_the_bag_one_line_130(graph_env, tmp_path) -> None:
    """Ctrl-C (SIGINT to the terminal's process group) of ``stewart-sim run`` on DDS."""
    out = tmp_path / 'run'
    env = {**os.environ, **graph_env}
    proc = subprocess.Popen(
        [sys.executable, '-m', 'stewart_sim.cli.main', 'run', 'heave_300mm', '--out', str(out),
         '--no-analysis', '--domain-id', graph_env['ROS_DOMAIN_ID'],
         '--set', 'trajectory.final_hold_s=600'],      # still running when interrupted
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    try:
        # Wait until every node runs and the recorder writes (bounds against hangs only).
        end = time.monotonic() + 240.0
        nodes: set[int] = set()
        while time.monotonic() < end and proc.poll() is None:
            nodes = _children(proc.pid)
            if len(nodes) >= 4 and list((out / 'bag').glob('*.mcap')):
                break
            time.sleep(0.5)
        assert proc.poll() is None and len(nodes) >= 4, proc.communicate()[1]
        time.sleep(2.0)
        nodes = _children(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)          # what a terminal's Ctrl-C does
        stdout, stderr = proc.communicate(timeout=120.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == EXIT_INTERRUPTED, stderr
    assert 'Traceback' not in stderr and 'KeyboardInterrupt' not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if 'interrupted' in ln]
    assert len(lines) == 1 and 'the nodes are stopped' in lines[0], stderr
    assert (out / 'bag' / 'metadata.yaml').is_file()      # closed by the recorder
    assert not [p for p in nodes if _alive(p)]


def test_a_hung_dds_teardown_does_not_hang_the_run(graph_env, monkeypatch) -> None:
    """The orchestrator's node closes within its timeout even when DDS's teardown hangs.

    Fast DDS 2.14 once deadlocked deleting the orchestrator's DataWriter after a realtime run
    (eProsima/Fast-DDS#6502; the run's bag was closed, the CLI waited 14 min): the close now
    says it did not finish, and the CLI entry then ends the process with the command's code.
    """
    import threading

    from stewart_sim.engines import dds

    for name in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE'):    # loopback, own domain
        monkeypatch.setenv(name, graph_env[name])
    monitor = dds._Monitor()
    release = threading.Event()
    real_destroy = monitor.node.destroy_node
    monkeypatch.setattr(monitor.node, 'destroy_node', lambda: (release.wait(), real_destroy()))
    try:
        assert monitor.close(timeout_s=0.5) is False
        assert dds.TEARDOWN_HUNG.is_set()
    finally:
        release.set()
        dds.TEARDOWN_HUNG.clear()
    # A clean close says so.
    assert dds._Monitor().close() is True and not dds.TEARDOWN_HUNG.is_set()


def test_the_cli_entry_exits_with_the_code_when_the_teardown_hung(tmp_path: Path) -> None:
    """``entry`` ends the process with the command's code, a hung non-daemon thread or not."""
    script = tmp_path / 'hung.py'
    script.write_text(
        'import threading, time\n'
        'from stewart_sim.cli import main as cli\n'
        'from stewart_sim.engines import dds\n'
        'dds.TEARDOWN_HUNG.set()\n'
        'threading.Thread(target=time.sleep, args=(3600,)).start()   # what exit would wait on\n'
        'cli.main = lambda: 3\n'
        'raise SystemExit(cli.entry())\n')
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 3, done.stderr


HALF_BUILT_FUTURE = '''
import gc, sys
from rclpy.task import Future
from stewart_sim.cli import main
sys.unraisablehook = main._unraisable_after_interrupt      # what the first Ctrl-C installs
half = Future.__new__(Future)        # what a KeyboardInterrupt inside Future.__init__ leaves
del half
gc.collect()

class Other:
    def __del__(self):
        raise ValueError('an unrelated error in a finaliser')

other = Other()
del other
gc.collect()
print('done')
'''


def test_an_interrupt_leaves_no_traceback_of_a_half_built_rclpy_future() -> None:
    """Only the half-built ``Future``'s AttributeError is dropped; other errors still print.

    A clean-clone run once printed ``Future.__del__``'s AttributeError after Ctrl-C of
    ``stewart-sim run`` (the interrupt had landed inside rclpy's ``Task`` construction).
    """
    done = subprocess.run([sys.executable, '-c', HALF_BUILT_FUTURE], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == 'done', done.stderr
    assert '_exception' not in done.stderr, done.stderr
    assert 'an unrelated error in a finaliser' in done.stderr, done.stderr
