"""The two engines side by side with the transport's ceiling, in one run.

Measures, taking turns so a busy shared machine slows every figure alike:

* the DDS ring ceiling (``bench_ring.measure_ring``): 2 and 3 rclpy processes passing the
  suite's messages round, as raw CDR on the C++ EventsExecutor (what the suite's nodes do now)
  and as message objects on the Python executor (what they did before);
* lockstep over DDS: ``stewart-sim run`` of a scenario on the DDS engine (plant, controller,
  trajectory, recorder as processes), the plant steps per wall second once stepping;
* the in-process engine on the same scenario: simulated seconds per wall second, with and
  without writing the bag.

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


def dds_lockstep(scenario: str, executor: str, overrides: list[str]) -> dict[str, Any]:
    """One DDS-engine run; steps per wall second once stepping (from its run.yaml)."""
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
    return {'steps': steps, 'stepping_wall_s': run['stepping_wall_s'],
            'steps_per_s': steps / run['stepping_wall_s'], 'run_wall_s': wall}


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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='heave_300mm')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    parser.add_argument('--repeats', type=int, default=2, help='rounds of every measurement')
    parser.add_argument('--ring-seconds', type=float, default=3.0)
    parser.add_argument('--json', help='write the figures here')
    args = parser.parse_args()
    overrides = [f'--set={s}' for s in args.set]
    sets = list(args.set)
    rows: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        rows.setdefault(key, []).append(value)
        print(f'  {key:44s} {value:10.1f}', flush=True)

    for r in range(args.repeats):
        print(f'round {r + 1} of {args.repeats} (load {os.getloadavg()[0]:.1f})', flush=True)
        for n in (2, 3):
            add(f'ring_{n}proc_raw_events_rounds_per_s', measure_ring(
                n, args.ring_seconds, raw=True, executor='events_until',
                repeats=1)['rounds_per_s'])
            add(f'ring_{n}proc_objects_single_rounds_per_s', measure_ring(
                n, args.ring_seconds, raw=False, executor='single', repeats=1)['rounds_per_s'])
        for ex in ('events', 'single'):
            add(f'dds_lockstep_{ex}_steps_per_s', dds_lockstep(args.scenario, ex,
                                                               overrides)['steps_per_s'])
        add('inprocess_realtime_factor_no_bag', inprocess(args.scenario, sets,
                                                          False)['realtime_factor'])
        add('inprocess_realtime_factor_bag', inprocess(args.scenario, sets,
                                                       True)['realtime_factor'])
    summary = {k: statistics.median(v) for k, v in rows.items()}
    summary['dds_over_ring_2proc'] = (summary['dds_lockstep_events_steps_per_s']
                                      / summary['ring_2proc_raw_events_rounds_per_s'])
    print('\nmedians:')
    for k, v in summary.items():
        print(f'  {k:44s} {v:10.3f}')
    result = {'scenario': args.scenario, 'overrides': args.set, 'medians': summary,
              'samples': rows, 'load_average': os.getloadavg(),
              'date': time.strftime('%Y-%m-%d %H:%M'), 'machine': platform.processor()
              or platform.machine(), 'cpus': os.cpu_count()}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
