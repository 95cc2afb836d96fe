"""What a DDS run loads before its nodes start, and what a node loads for what it does not run.

Issue #24 item 2: the orchestrator's parameter check (``build_run_spec``, the ``spec`` phase:
it runs before any node process is started) imported numba (for the machine fingerprint and
through the plant core's compiled drive step) and scipy (through the trajectory node's motion
profiles); the trajectory node imported scipy for the playback and washout profiles only, and
the analysis the motion fidelity for every run. Checked by what a fresh process has in
``sys.modules``, not by a time (bench/bench_engines.py measures that).
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

PROBE = textwrap.dedent("""
    import json, sys
    {code}
    print(json.dumps([m for m in ('numba', 'scipy', 'matplotlib') if m in sys.modules]))
""")


def _loaded(code: str) -> list[str]:
    done = subprocess.run([sys.executable, '-c', PROBE.format(code=code)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize('code', [
    # The spec phase of `stewart-sim run` on the DDS engine (the node modules' tables).
    "from stewart_sim.engines.scenario import build_run_spec\n"
    "build_run_spec('heave_300mm', engine='dds')",
    'import stewart_sim.trajectory.node',
    'import stewart_sim.plant.node',
    'import stewart_sim.analysis.report',
])
def test_start_up_loads_neither_numba_nor_scipy(code: str) -> None:
    assert _loaded(code) == []


def test_the_probe_sees_numba_where_the_drive_step_is_loaded() -> None:
    """The check can fail: the compiled drive step does load numba."""
    assert 'numba' in _loaded('import stewart_sim.plant.drive_kernel')


def test_the_fingerprint_names_the_installed_numba() -> None:
    from importlib.metadata import version

    from stewart_sim.engines.scenario import machine_fingerprint

    assert machine_fingerprint().endswith(f"numba {version('numba')}")


def test_stop_all_waits_for_each_process_as_long_as_its_own_timeout(tmp_path) -> None:
    """Per-process waits: a slow shutdown (1 s) given 3 s ends itself; given 0.2 s, SIGTERM."""
    import signal
    import time

    from stewart_sim.engines.procs import NodeProcess, stop_all

    slow = ('import signal, sys, time\n'
            'signal.signal(signal.SIGINT, lambda *_: (time.sleep(1.0), sys.exit(0)))\n'
            "open(%r, 'w').close()\ntime.sleep(60)\n")
    stubborn = ('import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n'
                "open(%r, 'w').close()\ntime.sleep(60)\n")

    def started(*codes: str) -> list[NodeProcess]:
        ready = [tmp_path / f'ready{time.monotonic_ns()}_{i}' for i in range(len(codes))]
        procs = [NodeProcess(f'p{i}', subprocess.Popen([sys.executable, '-c', c % str(r)]))
                 for i, (c, r) in enumerate(zip(codes, ready))]
        deadline = time.monotonic() + 60
        while not all(r.exists() for r in ready) and time.monotonic() < deadline:
            time.sleep(0.05)
        return procs

    assert stop_all(started(stubborn, slow), [0.2, 3.0]) == [-signal.SIGTERM, 0]
    assert stop_all(started(stubborn, slow), 0.2) == [-signal.SIGTERM, -signal.SIGTERM]


def test_stop_all_signals_every_process_then_escalates(tmp_path) -> None:
    """``stop_all``: SIGINT to each at once; one that ignores it is ended by SIGTERM."""
    import signal
    import time

    from stewart_sim.engines.procs import NodeProcess, stop_all

    # Each child says when it is up: a SIGINT during the interpreter's start-up exits 1 (the
    # KeyboardInterrupt of an import), not by the signal, which is not what is tested here.
    # The polite child handles SIGINT as Python does by default, set explicitly: Python keeps
    # an inherited SIG_IGN (a test run started as a background job of a non-interactive shell
    # ignores SIGINT), and the child would then never end on SIGINT. The nodes are not
    # affected: they install their own handlers (stewart_ros.startup).
    polite = ("import signal, time\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
              "open(%r, 'w').close()\ntime.sleep(60)\n")
    stubborn = ('import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n'
                "open(%r, 'w').close()\ntime.sleep(60)\n")
    ready = [tmp_path / f'ready{i}' for i in range(3)]
    procs = [NodeProcess('polite', subprocess.Popen(
                 [sys.executable, '-c', polite % str(ready[0])])),
             *(NodeProcess(f'stubborn{i}', subprocess.Popen(
                 [sys.executable, '-c', stubborn % str(path)]))
               for i, path in enumerate(ready[1:]))]
    deadline = time.monotonic() + 60
    while not all(p.exists() for p in ready) and time.monotonic() < deadline:
        time.sleep(0.05)
    codes = stop_all(procs, timeout_s=1.0)
    assert codes == [-signal.SIGINT, -signal.SIGTERM, -signal.SIGTERM]
    assert all(p.poll() is not None for p in procs)
