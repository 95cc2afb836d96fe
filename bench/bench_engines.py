"""The two engines side by side with the transport's ceiling, in one run.

Measures, taking turns so a busy shared machine slows every figure alike:

* the DDS ring ceiling (``bench_ring.measure_ring``): 2 and 3 rclpy processes passing the
  suite's messages round, as raw CDR on the C++ EventsExecutor (what the suite's nodes do now)
  and as message objects on the Python executor (what they did before);
* the ring with compiled hops (``executor='compiled'``, ``bench/ring_compiled.py``): the same
  2-process ring with no Python per message, bare and with the lockstep's compiled work in its
  hops (the plant's drive step in A, :data:`CONTROLLER_STEP_US` of busy CPU in B): what a
  lockstep whose message paths were compiled could reach, over the raw ring;
* lockstep over DDS: ``stewart-sim run`` of a scenario on the DDS engine (plant, controller,
  trajectory, recorder as processes), the plant steps per wall second once stepping;
* the in-process engine on the same scenario: simulated seconds per wall second, with and
  without writing the bag;
* start-up (#24 item 2, #25 item 6): ``node_startup_s``, from ``stewart-sim run`` to the first
  lockstep step (its run.yaml ``timings_s``: imports + spec + start-up); ``run_sh_over_duration``,
  ``./run.sh`` warm end to end (analysis and figures included) over the simulated duration;
  ``cli_help_s``, ``stewart-sim --help`` (median of 5 processes).

Goals (:data:`GOALS`): node start-up <= 3 s, lockstep over DDS >= 0.8x the 2-process ring,
run.sh <= 1.5x the simulated duration, help <= 1 s, all on a quiet machine: under load they
are reported, with the load average, not judged.

Run: ``source tools/env.sh && python bench/bench_engines.py [--scenario heave_300mm]
[--repeats 2] [--json bench/results/engines.json]``. Nothing here is a test.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench_ring beside this file

from bench_ring import measure_ring  # noqa: E402

#: key -> (comparison, target, what): the start-up and transport goals of #24 / #25.
GOALS = {
    'node_startup_s': ('<=', 3.0, '`stewart-sim run` to the first lockstep step [s]'),
    'dds_lockstep_over_ring2': ('>=', 0.8, 'lockstep over DDS / 2-process ring'),
    'run_sh_over_duration': ('<=', 1.5, '`./run.sh` warm / simulated duration'),
    'cli_help_s': ('<=', 1.0, '`stewart-sim --help` [s]'),
}
ROOT = Path(__file__).resolve().parent.parent


def dds_lockstep(scenario: str, executor: str, overrides: list[str]) -> dict[str, Any]:
    """One DDS-engine run; steps per wall second once stepping (from its run.yaml).

    Also its start-up: ``startup_s`` from the process's start to the first step (run.yaml's
    ``timings_s``: imports, spec, the engine's start-up).
    """
    import yaml

    from stewart_sim.engines.procs import resolve_executable, ros_environment

    out = Path(tempfile.mkdtemp(prefix='bench_engines_')) / 'run'
    env = ros_environment()
    env['STEWART_EXECUTOR'] = executor
    env.pop('ROS_DOMAIN_ID', None)         # a free domain of the run's own
    cmd = [str(resolve_executable('stewart_sim', 'stewart-sim')), 'run', scenario, '--out',
           str(out), '--no-analysis', *overrides]
    t0 = time.monotonic()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    wall = time.monotonic() - t0
    if done.returncode != 0:
        raise RuntimeError(done.stdout[-2000:] + done.stderr[-2000:])
    run = yaml.safe_load((out / 'run.yaml').read_text())
    steps = int(round(run['end_time_s'] * run['step_rate_hz']))
    shutil.rmtree(out.parent, ignore_errors=True)
    phases = run.get('timings_s', {})
    return {'steps': steps, 'stepping_wall_s': run['stepping_wall_s'],
            'steps_per_s': steps / run['stepping_wall_s'], 'run_wall_s': wall,
            'startup_s': sum(float(phases.get(k, 0.0)) for k in ('imports', 'spec', 'startup')),
            'timings_s': phases}


#: The four nodes on any CPU: the DDS engine's runs before the twentieth session (it now puts
#: the plant and the controller on one CPU, stewart_sim.engines.scenario.place_on_cpus).
UNPINNED = [f'--set={n}.cpu_affinity=[]' for n in ('plant', 'controller', 'trajectory',
                                                   'recorder')]


def ring_on_one_cpu(seconds: float) -> float:
    """Measure the 2-process raw ring with both processes on one CPU, as the loop runs.

    The processes inherit this process's CPU mask, set for the call and restored after.
    """
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {max(before)})
    try:
        return measure_ring(2, seconds, raw=True, executor='events_until',
                            repeats=1)['rounds_per_s']
    finally:
        os.sched_setaffinity(0, before)


class CpuHogs:
    """``n`` busy processes for the whole bench (``--load``): a loaded machine."""

    def __init__(self, n: int) -> None:
        self.procs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                      for _ in range(n)]

    def stop(self) -> None:
        for p in self.procs:
            p.kill()
            p.wait()


def run_sh(scenario: str) -> dict[str, Any]:
    """``./run.sh run SCENARIO`` warm (bootstrap current), end to end; wall over simulated."""
    import yaml

    out = Path(tempfile.mkdtemp(prefix='bench_run_sh_')) / 'run'
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)         # a free domain of the run's own
    t0 = time.monotonic()
    done = subprocess.run([str(ROOT / 'run.sh'), 'run', scenario, '--out', str(out)], env=env,
                          capture_output=True, text=True, timeout=1800)
    wall = time.monotonic() - t0
    if done.returncode != 0:
        raise RuntimeError(done.stdout[-2000:] + done.stderr[-2000:])
    run = yaml.safe_load((out / 'run.yaml').read_text())
    shutil.rmtree(out.parent, ignore_errors=True)
    return {'wall_s': wall, 'sim_s': float(run['end_time_s']),
            'over_duration': wall / float(run['end_time_s']), 'timings_s': run.get('timings_s')}


# The controller's compiled step as a node pays it: ~5 us in a hot loop, x2.5-3 in a node woken
# after the other processes ran (the plant's drive step measured 36 against 13.5 us there;
# docs/PERFORMANCE.md, seventeenth session).
CONTROLLER_STEP_US = 13.0


def cli_help(repeats: int = 5) -> dict[str, Any]:
    """Wall time of ``stewart-sim --help`` as a user calls it (median of fresh processes)."""
    from stewart_sim.engines.procs import resolve_executable

    exe = str(resolve_executable('stewart_sim', 'stewart-sim'))
    times = []
    for _ in range(repeats):
        t0 = time.monotonic()
        subprocess.run([exe, '--help'], capture_output=True, check=True, timeout=300)
        times.append(time.monotonic() - t0)
    return {'median_s': statistics.median(times), 'samples_s': times}


def dds_figures(scenario: str, repeats: int, ring_seconds: float = 3.0) -> dict[str, Any]:
    """Return the start-up and transport goals' figures, medians of ``repeats`` rounds.

    Per round, taking turns: the 2- and 3-process rings (raw CDR, EventsExecutor), one
    lockstep run over DDS (its steps per wall second and its start-up), ``./run.sh`` and
    ``stewart-sim --help``. For bench/benchmarks.py.
    """
    rows: dict[str, list[float]] = {}
    for _ in range(repeats):
        for n in (2, 3):
            rows.setdefault(f'ring_{n}proc_rounds_per_s', []).append(measure_ring(
                n, ring_seconds, raw=True, executor='events_until', repeats=1)['rounds_per_s'])
        dds = dds_lockstep(scenario, 'events', [])
        rows.setdefault('dds_lockstep_steps_per_s', []).append(dds['steps_per_s'])
        rows.setdefault('dds_lockstep_over_ring2', []).append(
            dds['steps_per_s'] / rows['ring_2proc_rounds_per_s'][-1])
        rows.setdefault('node_startup_s', []).append(dds['startup_s'])
        rows.setdefault('run_sh_over_duration', []).append(run_sh(scenario)['over_duration'])
        rows.setdefault('cli_help_s', []).append(cli_help()['median_s'])
    medians = {k: statistics.median(v) for k, v in rows.items()}
    return {'scenario': scenario, 'samples': rows, **medians, 'goals': judge(medians)}


def judge(summary: dict[str, float]) -> dict[str, dict[str, Any]]:
    """Each goal of :data:`GOALS` with its figure and whether it is met."""
    out = {}
    for key, (op, target, what) in GOALS.items():
        value = summary.get(key)
        met = None if value is None else (value <= target if op == '<=' else value >= target)
        out[key] = {'value': value, 'goal': f'{op} {target:g}', 'met': met, 'what': what}
    return out


def inprocess(scenario: str, overrides: list[str], with_bag: bool) -> dict[str, Any]:
    """One in-process run; real-time factor (simulated s per wall s)."""
    from stewart_sim.engines.inprocess import InProcessEngine
    from stewart_sim.engines.scenario import build_run_spec

    spec = build_run_spec(scenario, engine='inprocess', overrides=overrides)
    engine = InProcessEngine(spec)
    tmp = Path(tempfile.mkdtemp(prefix='bench_engines_'))
    try:
        result = engine.run(tmp / 'bag' if with_bag else None)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {'steps': result.steps, 'wall_s': result.wall_time_s,
            'realtime_factor': result.sim_time_s / result.wall_time_s,
            'us_per_step': result.wall_time_s / result.steps * 1e6}


def _summarise(rows: dict[str, list[float]]) -> tuple[dict[str, float], dict[str, Any]]:
    """Print and return the medians of ``rows`` and the goals judged on them."""
    summary = {k: statistics.median(v) for k, v in rows.items()}
    # Per round (the ring and the lockstep of one round ran in the same minutes), then the
    # median: the ratio the goal is about.
    ratios = [d / r for d, r in zip(rows['dds_lockstep_events_steps_per_s'],
                                    rows['ring_2proc_raw_events_rounds_per_s'])]
    rows['dds_lockstep_over_ring2'] = ratios
    summary['dds_lockstep_over_ring2'] = statistics.median(ratios)
    summary['dds_over_ring_2proc'] = summary['dds_lockstep_over_ring2']   # the earlier key
    # Beside it, not the goal: the lockstep over the ring whose two processes share one CPU
    # as the lockstep's plant and controller do (the transport without cross-CPU wake-ups),
    # and the lockstep with its nodes on any CPU (before the twentieth session) over the ring.
    for key, num, den in (
            ('dds_lockstep_over_ring2_one_cpu', 'dds_lockstep_events_steps_per_s',
             'ring_2proc_raw_events_one_cpu_rounds_per_s'),
            ('dds_lockstep_unpinned_over_ring2', 'dds_lockstep_unpinned_steps_per_s',
             'ring_2proc_raw_events_rounds_per_s')):
        if num in rows and den in rows:
            rows[key] = [a / b for a, b in zip(rows[num], rows[den])]
            summary[key] = statistics.median(rows[key])
    # Beside it, not the goal: over the ring of message objects on the Python executor, the
    # "bare rclpy ring" #24 measured (2480 rounds/s against lockstep's 1640: 0.66).
    objects = [d / r for d, r in zip(rows['dds_lockstep_events_steps_per_s'],
                                     rows['ring_2proc_objects_single_rounds_per_s'])]
    rows['dds_lockstep_over_objects_ring2'] = objects
    summary['dds_lockstep_over_objects_ring2'] = statistics.median(objects)
    # Beside it, not the goal either: the compiled ring doing the lockstep's compiled work,
    # over the raw ring of the same round (the most compiled message paths could give).
    if 'ring_2proc_compiled_lockstep_work_rounds_per_s' in rows:
        bound = [c / r for c, r in zip(rows['ring_2proc_compiled_lockstep_work_rounds_per_s'],
                                       rows['ring_2proc_raw_events_rounds_per_s'])]
        rows['compiled_lockstep_work_over_ring2'] = bound
        summary['compiled_lockstep_work_over_ring2'] = statistics.median(bound)
    print('\nmedians:')
    for k, v in summary.items():
        print(f'  {k:44s} {v:10.3f}')
    goals = judge(summary)
    for g in goals.values():
        verdict = 'n/a' if g['met'] is None else 'met' if g['met'] else 'NOT met'
        value = float('nan') if g['value'] is None else g['value']
        print(f'  {g["what"]:50s} {value:8.3f}  goal {g["goal"]:>6s}  {verdict}')
    return summary, goals


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='heave_300mm')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    parser.add_argument('--repeats', type=int, default=2, help='rounds of every measurement')
    parser.add_argument('--ring-seconds', type=float, default=3.0)
    parser.add_argument('--json', help='write the figures here')
    parser.add_argument('--no-startup', action='store_true',
                        help='skip ./run.sh and stewart-sim --help (the ring, the engines only)')
    parser.add_argument('--load', type=int, default=0, metavar='N',
                        help='N busy processes throughout (a loaded machine; goals reported '
                        'as measured)')
    args = parser.parse_args()
    hogs = CpuHogs(args.load)
    try:
        return _bench(args)
    finally:
        hogs.stop()


def _round(args: argparse.Namespace, overrides: list[str], sets: list[str],
           add: Any) -> None:
    """One round of every measurement, in turns (:func:`_bench`)."""
    for n in (2, 3):
        add(f'ring_{n}proc_raw_events_rounds_per_s', measure_ring(
            n, args.ring_seconds, raw=True, executor='events_until',
            repeats=1)['rounds_per_s'])
        add(f'ring_{n}proc_objects_single_rounds_per_s', measure_ring(
            n, args.ring_seconds, raw=False, executor='single', repeats=1)['rounds_per_s'])
    add('ring_2proc_compiled_rounds_per_s', measure_ring(
        2, args.ring_seconds, raw=True, executor='compiled', repeats=1)['rounds_per_s'])
    add('ring_2proc_compiled_lockstep_work_rounds_per_s', measure_ring(
        2, args.ring_seconds, raw=True, executor='compiled', plant_step=True,
        work_us=(0.0, CONTROLLER_STEP_US), repeats=1)['rounds_per_s'])
    add('ring_2proc_raw_events_one_cpu_rounds_per_s', ring_on_one_cpu(args.ring_seconds))
    for ex in ('events', 'single'):
        dds = dds_lockstep(args.scenario, ex, overrides)
        add(f'dds_lockstep_{ex}_steps_per_s', dds['steps_per_s'])
        if ex == 'events':
            add('node_startup_s', dds['startup_s'])
    add('dds_lockstep_unpinned_steps_per_s',
        dds_lockstep(args.scenario, 'events', UNPINNED + overrides)['steps_per_s'])
    if not args.no_startup:
        add('run_sh_over_duration', run_sh(args.scenario)['over_duration'])
        add('cli_help_s', cli_help()['median_s'])
    add('inprocess_realtime_factor_no_bag', inprocess(args.scenario, sets,
                                                      False)['realtime_factor'])
    add('inprocess_realtime_factor_bag', inprocess(args.scenario, sets,
                                                   True)['realtime_factor'])


def _bench(args: argparse.Namespace) -> int:
    """Run the rounds of :func:`main`; write the figures to ``args.json``."""
    overrides = [f'--set={s}' for s in args.set]
    sets = list(args.set)
    rows: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        rows.setdefault(key, []).append(value)
        print(f'  {key:44s} {value:10.1f}', flush=True)

    # Not counted: the first in-process run of this process loads the compiled kernels from
    # numba's cache and imports the engine (round 1 read 0.6x real time against 39x after).
    print('warm-up: one in-process run without the bag (not counted)', flush=True)
    inprocess(args.scenario, sets, False)
    if not args.no_startup:
        # `./run.sh` warm means its bootstrap finds everything current. After a source change
        # its first call rebuilds install/ (a 2026-12-24 round: 16x the simulated time, the
        # other two 1.0x and 1.5x), so bring it up to date here, not counted.
        print('warm-up: tools/bootstrap.sh (not counted)', flush=True)
        subprocess.run([str(ROOT / 'tools' / 'bootstrap.sh')], check=True,
                       stdout=subprocess.DEVNULL, timeout=1800)
    for r in range(args.repeats):
        print(f'round {r + 1} of {args.repeats} (load {os.getloadavg()[0]:.1f})', flush=True)
        _round(args, overrides, sets, add)
    summary, goals = _summarise(rows)
    result = {'scenario': args.scenario, 'overrides': args.set, 'cpu_hogs': args.load,
              'medians': summary,
              'goals': goals,
              'samples': rows, 'load_average': os.getloadavg(),
              'date': time.strftime('%Y-%m-%d %H:%M'), 'machine': platform.processor()
              or platform.machine(), 'cpus': os.cpu_count()}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
