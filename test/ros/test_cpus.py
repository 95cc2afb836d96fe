"""Where a node's threads run (stewart_ros.cpus): every thread pinned, later ones too; refusals.

The pinning runs in a child process: pinned, this test process would start every node process
of the suite after it on that CPU.
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

from stewart_ros.cpus import CPU_AFFINITY_PARAM, allowed_cpus, pin_process

CHILD = textwrap.dedent('''
    import json, os, sys, threading
    from stewart_ros.cpus import pin_process

    stop = threading.Event()
    before = threading.Thread(target=stop.wait)       # a thread that exists before the pin
    before.start()
    logs = []
    done = pin_process(json.loads(sys.argv[1]), lambda level, text: logs.append((level, text)),
                       'test')
    seen = {}
    after = threading.Thread(target=lambda: seen.update(
        after=sorted(os.sched_getaffinity(threading.get_native_id()))))
    after.start()
    after.join()
    seen['before'] = sorted(os.sched_getaffinity(before.native_id))
    seen['main'] = sorted(os.sched_getaffinity(0))
    stop.set()
    print(json.dumps({'done': done, 'logs': logs, **seen}))
''')


def _child(cpus: list[int]) -> dict:
    out = subprocess.run([sys.executable, '-c', CHILD, json.dumps(cpus)], capture_output=True,
                         text=True, timeout=60, check=True)
    return json.loads(out.stdout)


@pytest.mark.skipif(len(allowed_cpus()) < 2, reason='one CPU: nothing to choose')
def test_every_thread_and_every_later_one_runs_on_the_cpus() -> None:
    cpu = allowed_cpus()[-1]
    got = _child([cpu])
    assert got['done'] and got['main'] == got['before'] == got['after'] == [cpu], got
    assert got['logs'] == [['info', f'test: threads on CPU {cpu} (cpu_affinity)']]


def test_a_cpu_not_available_is_refused_by_name_and_nothing_moves() -> None:
    every = allowed_cpus()
    absent = max(every) + 1
    got = _child([every[0], absent])
    assert not got['done'] and got['main'] == got['before'] == got['after'] == every, got
    (level, text), = got['logs']
    assert level == 'warn' and f'CPU {absent} not available' in text, text


def test_no_cpus_leave_the_process_as_it_is() -> None:
    logs: list = []
    assert not pin_process([], lambda *a: logs.append(a), 'test') and not logs
    assert CPU_AFFINITY_PARAM.type_name == 'int[]'
