"""Lockstep in any start order, with a foreign subscriber up first (issue #23, item 1).

Plant, controller and trajectory are started by hand, one after the other, as ``ros2 run``
does (:mod:`stewart_sim.engines.procs`, the executables of the build), each once the previous
one said it is ready and :data:`DELAY_S` later, in each of the 6 orders. A foreign ``/legs/state``
subscriber (as PlotJuggler is) is up before any of them: it must open no start gate.

* With the parameters ``stewart-sim run`` gives the nodes (its role gates, a recorder started
  first), every order reaches the end of the profile and the recorder's bag equals the bag of
  ``stewart-sim run`` of the same scenario (in-process engine), message for message.
* With the nodes' own defaults, as the README's three shells start them (no recorder), every
  order reaches the end of the run. Before the role-gate defaults, the plant-first orders
  deadlocked: the plant's gate opened on the foreign subscriber (or without the trajectory) and
  step 0 of ``/clock`` went out before the trajectory subscribed to it.
"""
from __future__ import annotations

import itertools
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
from support.faults_graph import FaultRun, Observer

from stewart_interfaces.msg import LockstepReport
from stewart_sim.bags import compare_bags_exact
from stewart_sim.engines.procs import resolve_executable, ros_environment
from stewart_sim.engines.scenario import build_run_spec

pytestmark = [pytest.mark.graph, pytest.mark.slow]

#: A short heave (0.8 s of profile + 0.5 s settle at 1 kHz): the start is what is tested.
SHORT = ['trajectory.amplitude_m=0.05', 'trajectory.rise_s=0.3', 'trajectory.hold_s=0.1',
         'trajectory.start_delay_s=0.1', 'trajectory.final_hold_s=0.1']
PRODUCERS = ('plant', 'controller', 'trajectory')
ORDERS = list(itertools.permutations(PRODUCERS))
#: What each node logs once its constructor is done (it then waits at its start gate).
READY = {'plant': 'plant ready', 'controller': 'controller ready', 'trajectory': 'accepted',
         'recorder': 'Recording'}
DELAY_S = 2.0           # wall time between one node being ready and the next one's start
START_TIMEOUT_S = 120.0  # a node's start-up on this loaded machine takes 8-15 s
RUN_TIMEOUT_S = 120.0    # from the last start to the end of the run


def _order_id(order: tuple[str, ...]) -> str:
    return '-'.join(order)


def _start_in_order(run: FaultRun, names: tuple[str, ...]) -> None:
    for name in names:
        proc = run.start(name)
        log = run.out / 'logs' / f'{name}{run.starts[name]}.log'
        deadline = time.monotonic() + START_TIMEOUT_S
        while READY[name] not in (log.read_text(errors='replace') if log.exists() else ''):
            assert proc.poll() is None, f'{name} exited:\n{run.log(name)}'
            assert time.monotonic() < deadline, f'{name} not ready:\n{run.log(name)}'
            time.sleep(0.05)
        time.sleep(DELAY_S)


def _latest_reports(observer: Observer) -> dict[str, Any]:
    return {msg.node: msg for _, msg in observer.snapshot().reports}


def _finished(reports: dict[str, Any]) -> bool:
    return all(n in reports and reports[n].state == LockstepReport.STATE_FINISHED
               for n in PRODUCERS)


def _recorded_everything(reports: dict[str, Any], topics: tuple[str, ...]) -> bool:
    rec = reports.get('recorder')
    if rec is None:
        return False
    received = dict(zip(rec.topics, rec.counts))
    for topic in topics:
        published = sum(dict(zip(r.topics, r.counts)).get(topic, 0)
                        for n, r in reports.items() if n != 'recorder')
        if received.get(topic, 0) < published:
            return False
    return True


def _why(run: FaultRun, observer: Observer) -> str:
    reports = _latest_reports(observer)
    lines = [f'{n}: state {r.state} step {r.step} waiting for {r.waiting_for!r}'
             for n, r in reports.items()]
    tails = [f'--- {n}\n' + '\n'.join(run.log(n).splitlines()[-8:]) for n in run.procs]
    return '\n'.join(lines + tails)


@pytest.fixture(scope='module')
def reference_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return the bag of ``stewart-sim run`` of the short heave (in-process engine)."""
    out = tmp_path_factory.mktemp('reference')
    args = ['run', 'heave_300mm', '--engine', 'inprocess', '--out', str(out), '--no-analysis']
    for item in SHORT:
        args += ['--set', item]
    done = subprocess.run([str(resolve_executable('stewart_sim', 'stewart-sim')), *args],
                          env=ros_environment(), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return out / 'bag'


@pytest.fixture
def foreign_observer() -> Any:
    """Yield a /legs/state subscriber (and reports' reader) that is no node's peer."""
    observer = Observer(legs=True)
    yield observer
    observer.close()


@pytest.mark.timeout(900)
@pytest.mark.parametrize('order', ORDERS, ids=_order_id)
def test_any_start_order_gives_the_bag_of_stewart_sim_run(order, reference_bag, graph_env,
                                                          tmp_path, foreign_observer) -> None:
    spec = build_run_spec('heave_300mm', engine='dds', overrides=SHORT)
    run = FaultRun(spec, tmp_path, graph_env)
    try:
        _start_in_order(run, ('recorder', *order))
        assert foreign_observer.wait(
            lambda s: _finished(r := {m.node: m for _, m in s.reports})
            and _recorded_everything(r, spec.recorded_topics), RUN_TIMEOUT_S), \
            _why(run, foreign_observer)
    finally:
        codes = run.stop()
    assert codes['recorder'] == 0, run.log('recorder')
    diff = compare_bags_exact(tmp_path / 'bag', reference_bag)
    assert diff.identical, diff
    assert diff.topics['/legs/state'] == round(spec.end_time_s * spec.step_rate_hz) + 1


@pytest.mark.timeout(900)
@pytest.mark.parametrize('order', ORDERS, ids=_order_id)
def test_the_readme_by_hand_runs_in_any_start_order(order, graph_env, tmp_path,
                                                    foreign_observer) -> None:
    """The nodes' own start gates (no wait_for_subscribers given), as the README starts them.

    Only the end time is given (so that the run ends); no recorder, and none of the
    orchestrator's lockstep wiring (its /clock rate, the recorder's feed, the demand blocks).
    """
    spec = build_run_spec('heave_300mm', engine='dds', overrides=SHORT)
    run = FaultRun(spec, tmp_path, graph_env, record=False)
    for name in PRODUCERS:
        for wiring in ('wait_for_subscribers', 'record_feed_topics', 'demand_blocks',
                       'clock_rate_hz'):
            run.sections[name].pop(wiring, None)
    run.sections['plant'].pop('recorder_window_steps')
    try:
        _start_in_order(run, order)
        assert foreign_observer.wait(lambda s: _finished({m.node: m for _, m in s.reports}),
                                     RUN_TIMEOUT_S), _why(run, foreign_observer)
        end_step = round(spec.end_time_s * spec.step_rate_hz)
        assert _latest_reports(foreign_observer)['plant'].step == end_step
        # What a foreign subscriber sees: each step at most once, in order, on the step grid,
        # up to the end step. It is no node's peer and no gate or window waits for it (#23): a
        # KEEP_LAST writer history (STREAM_DEPTH) drops what it has not taken when it falls that
        # far behind (seen in CI: the first 727 steps missed at the start, and 48 mid-run with
        # this process loaded). Every step once is the recorder's guarantee, judged with the
        # bag in test_any_start_order_gives_the_bag_of_stewart_sim_run.
        # Nor does anything wait for its discovery: with the plant started last, the run (1 s)
        # can be over before the observer has matched the plant's new writer (CI: it saw no
        # LegState in the order controller-trajectory-plant). With the plant up DELAY_S or more
        # before the run starts, it has matched. It may still be taking its queue when the run
        # ends (a Python process on the loaded cores): its newest sample is never dropped, so
        # it is given a few seconds to get there.
        foreign_observer.wait(lambda s: not s.legs or s.legs[-1][1] >= end_step * 1_000_000,
                              10.0)
        stamps = [ns for _, ns, _ in foreign_observer.snapshot().legs]
        assert stamps or order[-1] == 'plant', 'the foreign observer saw no LegState'
        assert all(ns % 1_000_000 == 0 for ns in stamps)
        assert all(a < b for a, b in zip(stamps, stamps[1:])), 'a step twice or out of order'
        assert not stamps or stamps[-1] == end_step * 1_000_000
        logs = {n: run.log(n) for n in PRODUCERS}
    finally:
        run.stop()
    # The logs do not contradict themselves: no stall is reported as a start-gate wait.
    for name, text in logs.items():
        assert 'start gate open' in text, text
        assert 'waiting for peers (start gate)' not in text, text
