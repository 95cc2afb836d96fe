"""Every bag tool on a killed recorder's bag and on inputs that are no bag.

Every bag tool on the bag of a killed recorder and on inputs that are no bag (issue #13,
defect 6 and "truncated, empty, wrong-storage or non-bag inputs to every bag tool").

A killed writer's bag is recovered by ``stewart-sim bag recover`` (reporting what was lost) or by
``analyse`` itself with a notice; docs/BAGS.md's reader snippets work on the result. A bad input
gives every tool one line naming the problem and a non-zero exit code, never a traceback.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from stewart_sim import bags as B

ROOT = Path(__file__).resolve().parents[2]
N_MESSAGES = 1000

_KILLED_WRITER = textwrap.dedent('''
    import sys, time
    from stewart_sim.bags import BagWriter
    from stewart_ros.convert import legs_to_msg
    w = BagWriter(sys.argv[1], chunk_size_bytes=4096).open()
    w.add_topic('/legs/state', 'stewart_interfaces/msg/LegState')
    for k in range(int(sys.argv[2])):
        w.write_message('/legs/state', k * 1_000_000,
                        legs_to_msg(k * 1_000_000, [1.0 + 1e-4 * k] * 6, [0.0] * 6, [0.0] * 6))
    print(len(w._writer.storage.chunk.msgs.get(1, [])), flush=True)
    time.sleep(60)   # killed here, with a pending, unwritten chunk
''')


def killed_bag(where: Path, n: int = N_MESSAGES) -> tuple[Path, int]:
    """Write a bag and SIGKILL its writer; return its directory and the unwritten messages."""
    bag = where / 'killed'
    proc = subprocess.Popen([sys.executable, '-c', _KILLED_WRITER, str(bag), str(n)],
                            stdout=subprocess.PIPE, text=True)
    try:
        pending = int(proc.stdout.readline())
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    assert not (bag / 'metadata.yaml').exists()
    return bag, pending


def tool(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def one_line_error(proc: subprocess.CompletedProcess, rc: int, named: str) -> None:
    assert proc.returncode == rc, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert 'Traceback' not in proc.stderr + proc.stdout
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and named in lines[0], lines


def test_bag_recover_subcommand_reports_what_was_lost(tmp_path: Path) -> None:
    bag, pending = killed_bag(tmp_path)
    info = tool('stewart_sim.cli.main', 'bag', 'info', str(bag))
    one_line_error(info, 1, 'stewart-sim bag recover')
    proc = tool('stewart_sim.cli.main', 'bag', 'recover', str(bag))
    assert proc.returncode == 0, proc.stderr
    kept = N_MESSAGES - pending
    assert f'recovered {kept} messages' in proc.stdout, proc.stdout
    assert 'bytes after the last complete chunk dropped' in proc.stdout
    assert [m.msg.length_m[0] for m in B.read_messages(bag)] == pytest.approx(
        [1.0 + 1e-4 * k for k in range(kept)])
    assert (bag / 'killed.mcap.damaged').exists()          # the damaged original is kept
    info = tool('stewart_sim.cli.main', 'bag', 'info', str(bag))
    assert info.returncode == 0 and f'{kept} messages on 1 topics' in info.stdout


def test_analyse_recovers_a_killed_bag_with_a_notice(tmp_path: Path) -> None:
    bag, pending = killed_bag(tmp_path)
    proc = tool('stewart_sim.analysis.report', str(bag), '--quiet', '--json',
                str(tmp_path / 'm.json'))
    assert 'recovered' in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr
    assert (bag / 'metadata.yaml').exists()
    # A LegState-only bag has no demand to analyse: a clear error or metrics, never a crash.
    assert proc.returncode in (0, 2), proc.stderr


def _snippets() -> list[str]:
    """Return the Python blocks of docs/BAGS.md that read a bag (both readers)."""
    text = (ROOT / 'docs' / 'BAGS.md').read_text()
    blocks = re.findall(r'```python\n(.*?)```', text, flags=re.S)
    return [b for b in blocks if 'make_reader' in b or 'AnyReader' in b]


def test_docs_reader_snippets_work_on_a_recovered_bag(tmp_path: Path) -> None:
    bag, pending = killed_bag(tmp_path)
    assert tool('stewart_sim.cli.main', 'bag', 'recover', str(bag)).returncode == 0
    run = tmp_path / 'heave_run'
    shutil.copytree(bag, run / 'bags' / 'heave_run')
    (run / 'bags' / 'heave_run' / 'killed.mcap').rename(run / 'bags' / 'heave_run' /
                                                        'heave_run.mcap')
    meta = run / 'bags' / 'heave_run' / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('killed.mcap', 'heave_run.mcap'))
    snippets = _snippets()
    assert snippets, 'docs/BAGS.md lost its reader snippets'
    for code in snippets:
        assert '...' in code                       # the loop body a reader fills in
        prog = ('from pathlib import Path\ncount = [0]\n' + code.replace('...', 'count[0] += 1')
                + '\nprint("read", count[0])\n')
        proc = subprocess.run([sys.executable, '-c', prog], cwd=run, capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 0, code + proc.stderr[-2000:]
        assert f'read {N_MESSAGES - pending}' in proc.stdout, code + proc.stdout


def test_docs_stream_reader_snippet_reads_a_killed_bag_unrecovered(tmp_path: Path) -> None:
    """docs/BAGS.md's reader for an unrecovered file: every message of the complete chunks."""
    bag, pending = killed_bag(tmp_path)
    text = (ROOT / 'docs' / 'BAGS.md').read_text()
    code = next(b for b in re.findall(r'```python\n(.*?)```', text, flags=re.S)
                if 'StreamReader' in b)
    where = tmp_path / 'bags' / 'heave_run'
    where.mkdir(parents=True)
    shutil.copy(bag / 'killed.mcap', where / 'heave_run.mcap')
    prog = 'count = [0]\n' + code.replace('...', 'count[0] += 1') + '\nprint("read", count[0])\n'
    proc = subprocess.run([sys.executable, '-c', prog], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f'read {N_MESSAGES - pending}' in proc.stdout, proc.stdout


def _bad_inputs(tmp_path: Path) -> dict[str, Path]:
    out: dict[str, Path] = {}
    out['missing'] = tmp_path / 'nope'
    (tmp_path / 'empty_dir').mkdir()
    out['empty_dir'] = tmp_path / 'empty_dir'
    (tmp_path / 'text_file').write_text('not a bag\n')
    out['text_file'] = tmp_path / 'text_file'
    d = tmp_path / 'empty_mcap'
    d.mkdir()
    (d / 'empty_mcap.mcap').write_bytes(b'')
    out['empty_mcap'] = d
    d = tmp_path / 'garbage_mcap'
    d.mkdir()
    (d / 'garbage_mcap.mcap').write_bytes(os.urandom(5000))
    out['garbage_mcap'] = d
    d = tmp_path / 'sqlite_bag'
    d.mkdir()
    (d / 'metadata.yaml').write_text(textwrap.dedent('''\
        rosbag2_bagfile_information:
          version: 5
          storage_identifier: sqlite3
          relative_file_paths: [sqlite_bag_0.db3]
          duration: {nanoseconds: 0}
          starting_time: {nanoseconds_since_epoch: 0}
          message_count: 0
          topics_with_message_count: []
        '''))
    (d / 'sqlite_bag_0.db3').write_bytes(b'SQLite format 3\x00' + bytes(100))
    out['sqlite_bag'] = d
    bag, _ = killed_bag(tmp_path / 'trunc_src')
    assert tool('stewart_sim.cli.main', 'bag', 'recover', str(bag)).returncode == 0
    d = tmp_path / 'truncated'
    shutil.copytree(bag, d)
    (d / 'killed.mcap.damaged').unlink()
    data = (d / 'killed.mcap').read_bytes()
    (d / 'killed.mcap').write_bytes(data[: len(data) // 3])    # metadata.yaml, cut MCAP
    out['truncated'] = d
    d = tmp_path / 'bad_yaml'
    d.mkdir()
    (d / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2\n')
    out['bad_yaml'] = d
    return out


@pytest.fixture(scope='module')
def bad_inputs(tmp_path_factory) -> dict[str, Path]:
    return _bad_inputs(tmp_path_factory.mktemp('bad_bags'))


BAD = ['missing', 'empty_dir', 'text_file', 'empty_mcap', 'garbage_mcap', 'sqlite_bag',
       'truncated', 'bad_yaml']


@pytest.mark.parametrize('kind', BAD)
def test_bag_info_on_bad_input(bad_inputs, kind: str) -> None:
    proc = tool('stewart_sim.cli.main', 'bag', 'info', str(bad_inputs[kind]))
    one_line_error(proc, 1, bad_inputs[kind].name)


@pytest.mark.parametrize('kind', BAD)
def test_bag_recover_on_bad_input(bad_inputs, tmp_path: Path, kind: str) -> None:
    src = bad_inputs[kind]
    target = tmp_path / src.name
    if src.is_dir():
        shutil.copytree(src, target)
    elif src.exists():
        shutil.copy(src, target)
    proc = tool('stewart_sim.cli.main', 'bag', 'recover', str(target))
    # 'truncated' (a metadata.yaml over an MCAP cut inside its one chunk) has nothing to
    # recover either: said in one line.
    one_line_error(proc, 1, src.name)


@pytest.mark.parametrize('kind', BAD)
def test_analyse_on_bad_input(bad_inputs, tmp_path: Path, kind: str) -> None:
    src = bad_inputs[kind]
    target = tmp_path / src.name
    if src.is_dir():
        shutil.copytree(src, target)
    elif src.exists():
        shutil.copy(src, target)
    proc = tool('stewart_sim.analysis.report', str(target), '--quiet')
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert 'Traceback' not in proc.stderr + proc.stdout
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith('analyse:')]
    assert len(errors) == 1, proc.stderr


@pytest.mark.parametrize('kind', BAD)
def test_compare_bags_exact_on_bad_input(bad_inputs, kind: str) -> None:
    """The library entry points raise BagError (what the tools turn into their one line)."""
    with pytest.raises(B.BagError):
        list(B.read_messages(bad_inputs[kind]))
