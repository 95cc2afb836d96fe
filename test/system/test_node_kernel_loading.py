"""A node loads the compiled code it runs before it steps, and only that (issue #24 item 2).

The plant and the controller node load the model's compiled entry points when they are
configured (``stewart_model.kernels.ensure_loaded`` with the groups each calls) or earlier,
as ``run_node``'s preload (``stewart_sim.plant.core.load_compiled``,
``stewart_control.controller.load_compiled``). An entry point first called in the middle of a
run would be loaded from numba's cache then: a pause of tens of milliseconds that a realtime
partner's watchdog sees. Loading every group in every node instead cost the start-up about
0.2-0.4 CPU seconds per node (docs/PERFORMANCE.md, fifteenth session).

Checked in a fresh process by numba's own bookkeeping (each dispatcher's loaded signatures),
not by a time: the nodes' preloads, then the adapters built as both engines build them (the
configure transition: what it loads is still before the first step), then the in-process
engine's message path (the adapters the nodes run, message by message) to the end of the run.
Nothing may be loaded after the first step.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

PROBE = textwrap.dedent("""
    import gc, json, sys
    from numba.core.dispatcher import Dispatcher

    def loaded():
        out = set()
        for obj in gc.get_objects():
            if isinstance(obj, Dispatcher):
                name = obj.py_func.__module__ + '.' + obj.py_func.__qualname__
                out.update((name, str(sig)) for sig in obj.overloads)
        return out

    from stewart_control.controller import load_compiled as controller_preload
    from stewart_sim.plant.core import load_compiled as plant_preload
    plant_preload()
    controller_preload()
    preloaded = loaded()

    from stewart_sim.engines import block, inprocess
    from stewart_sim.engines.scenario import build_run_spec
    # The block path's compiled segment is the in-process engine's own, not a node's.
    block.BlockLoop.load_kernel = lambda self: None
    engine = inprocess.InProcessEngine(build_run_spec({scenario!r}, engine='inprocess',
                                                      overrides={overrides!r}))
    configured = loaded()
    result = engine.run(None, path='messages')
    assert result.path == 'messages', result.path
    print(json.dumps({{'steps': result.steps,
                      'at_configure': sorted(n for n, _ in configured - preloaded),
                      'while_running': sorted(n for n, _ in loaded() - configured)}}))
""")


@pytest.mark.parametrize('scenario, overrides', [
    ('heave_300mm', []),
    # The simulated pose tracker, the markers and the monitors at the step rate.
    ('heave_300mm', ['plant.tracker_rate_hz=100.0', 'plant.marker_rate_hz=1000.0',
                     'plant.monitor_rate_hz=1000.0', 'controller.monitor_rate_hz=1000.0']),
])
def test_nothing_compiled_is_loaded_after_the_first_step(scenario, overrides):
    env = dict(os.environ)
    if env.get('NUMBA_DISABLE_JIT', '0') not in ('', '0'):
        pytest.skip('numba is disabled: nothing is compiled or loaded')
    done = subprocess.run(
        [sys.executable, '-c', PROBE.format(scenario=scenario, overrides=overrides)],
        capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    facts = json.loads(done.stdout.strip().splitlines()[-1])
    assert facts['steps'] > 0
    assert facts['while_running'] == [], (
        f'compiled entry points first loaded in the middle of the run: '
        f'{facts["while_running"]} (add their group to the node\'s preload)')
