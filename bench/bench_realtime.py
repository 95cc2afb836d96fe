"""Realtime ``heave_300mm`` on DDS, quiet and under CPU hogs, side by side (issue #25 item 1).

Runs ``stewart-sim run heave_300mm --realtime`` (the three nodes and the recorder as users run
them, SCHED_FIFO where permitted) once per load case -- ``--hogs 0,2``: no hog, then two
busy-looping processes at normal priority -- and, with ``--compare-normal``, the same cases
with every node's ``realtime_priority`` 0 (normal scheduling, for the difference). Reports,
from each run's ``verdict.json`` and ``run.yaml``: the plant's deadline misses, the fraction of
plant steps that applied a command new since the step before (*fresh*), the fraction commanded
at all (a held command within the watchdog timeout), watchdog trips, the z RMS tracking
error and the CPU time the VM's host took from this machine during the run (*steal*, from
``/proc/stat``: a vCPU the host does not run wakes no thread on time), next to the goals
(two hogs: fresh >= 99 % and z RMS <= 0.05 mm; quiet: fresh >= 99.9 %).
The machine's load average is printed with every case: other work on the machine counts as
load too. ``--repeat N`` runs the cases N rounds, taking turns, and adds the median of each
case's rounds (one run can be lucky or not: a few late steps are 0.1 %). Run: ``source
tools/env.sh && python bench/bench_realtime.py [--hogs 0,2] [--compare-normal] [--repeat 3]
[--set plant.command_grace_s=0.0003] [--out runs/bench_realtime]``.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

#: A realtime heave_300mm run takes ~20 s; one that has not ended by then hangs [s].
RUN_TIMEOUT_S = 300.0
GOALS = {0: (0.999, None), 2: (0.99, 0.05e-3)}     # hogs -> (fresh fraction, z RMS m)
NORMAL = ['--set', 'plant.realtime_priority=0', '--set', 'controller.realtime_priority=0',
          '--set', 'trajectory.realtime_priority=0']


def steal_s() -> float:
    """CPU time the hypervisor took from this machine's CPUs since boot (s; 0 when unknown).

    The ``steal`` column of ``/proc/stat``'s ``cpu`` line, in clock ticks.
    """
    try:
        fields = Path('/proc/stat').read_text().splitlines()[0].split()
        return int(fields[8]) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return 0.0


def _hog() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', 'while True: pass'])


def run_case(out: Path, hogs: int, normal: bool, repeat: int = 0,
             sets: tuple[str, ...] = ()) -> dict[str, Any]:
    """Run one realtime heave under ``hogs`` busy processes; return its figures.

    ``sets``: ``node.parameter=value`` overrides, passed to ``stewart-sim run --set``.
    """
    folder = out / f'hogs{hogs}_{"normal" if normal else "fifo"}{f"_{repeat}" if repeat else ""}'
    procs = [_hog() for _ in range(hogs)]
    load0 = os.getloadavg()[0]
    t0, steal0 = time.monotonic(), steal_s()
    try:
        try:
            run = subprocess.run([sys.executable, '-m', 'stewart_sim.cli.main', 'run',
                                  'heave_300mm', '--realtime', '--out', str(folder),
                                  '--no-analysis', *(NORMAL if normal else []),
                                  *(a for kv in sets for a in ('--set', kv))],
                                 capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired as err:        # reported, not waited on for ever
            run = subprocess.CompletedProcess(err.cmd, -1, '',
                                              f'no end within {RUN_TIMEOUT_S:g} s')
    finally:
        for p in procs:
            p.kill()
            p.wait()
    figures: dict[str, Any] = {'hogs': hogs, 'scheduling': 'normal' if normal else 'SCHED_FIFO',
                               'repeat': repeat,
                               'exit': run.returncode, 'load': (load0 + os.getloadavg()[0]) / 2,
                               'wall_s': time.monotonic() - t0, 'steal_s': steal_s() - steal0}
    verdict = folder / 'verdict.json'
    if not verdict.is_file():
        figures['error'] = (run.stderr or run.stdout)[-500:]
        return figures
    checks = {c['name']: c for c in json.loads(verdict.read_text())['checks']}
    counters = (yaml.safe_load((folder / 'run.yaml').read_text()) or {}).get(
        'counters', {}).get('plant', {})
    # "<misses> of <steps> plant steps ...": the plant's steps of the run
    steps = max(int(checks['deadline_miss_fraction']['detail'].split(' of ')[1].split()[0]), 1)
    figures.update(
        deadline_misses=checks['deadline_miss_fraction']['value'],
        fresh=checks.get('fresh_command_fraction', {}).get('value'),
        commanded=int(counters.get('commanded_steps', 0)) / steps,
        trips=checks['watchdog_trips']['value'],
        z_rms_m=checks.get('tracking_rms_m', {}).get('value'),
        passed=all(c['passed'] for c in checks.values()))
    return figures


def _goal_text(f: dict[str, Any]) -> str:
    fresh_goal, rms_goal = GOALS.get(f['hogs'], (None, None))
    parts = []
    if fresh_goal is not None and f.get('fresh') is not None:
        met = 'met' if f['fresh'] >= fresh_goal else 'NOT met'
        parts.append(f'fresh >= {fresh_goal:.1%}: {met}')
    if rms_goal is not None and f.get('z_rms_m') is not None:
        parts.append(f"z RMS <= {rms_goal * 1e3:.2f} mm: "
                     f"{'met' if f['z_rms_m'] <= rms_goal else 'NOT met'}")
    return '; '.join(parts)


def _row(f: dict[str, Any]) -> str:
    if 'error' in f:
        return (f"| {f['hogs']} | {f['scheduling']} | {f['load']:.1f} | run failed (exit "
                f"{f['exit']}): {f['error'].splitlines()[-1] if f['error'] else ''} | | | | | | |")
    fresh = f'{f["fresh"]:.2%}' if f.get('fresh') is not None else 'n/a'
    rms = f'{f["z_rms_m"] * 1e3:.4f}' if f.get('z_rms_m') is not None else 'n/a'
    return (f"| {f['hogs']} | {f['scheduling']} | {f['load']:.1f} | "
            f"{f['deadline_misses']:.2%} | {fresh} | {f['commanded']:.2%} | {f['trips']} | "
            f"{rms} | {f.get('steal_s', 0.0) * 1e3:.0f} | "
            f"{'passed' if f['passed'] else 'failed'} | {_goal_text(f)} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--hogs', default='0,2', help='comma-separated CPU hog counts')
    parser.add_argument('--compare-normal', action='store_true',
                        help='also run every case with normal scheduling')
    stamp = _dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    parser.add_argument('--out', default=f'runs/bench_realtime-{stamp}', help='run folders')
    parser.add_argument('--repeat', type=int, default=1,
                        help='rounds of all cases (taking turns); the goals are judged on every '
                        'round and on the median')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                        help='a parameter override for every run (repeatable), e.g. '
                        'plant.command_grace_s=0.0003')
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f'--repeat {args.repeat}: at least 1')
    out = Path(args.out)
    cases = [(int(h), normal, r) for r in range(args.repeat) for h in args.hogs.split(',')
             for normal in ((False, True) if args.compare_normal else (False,))]
    print(f'realtime heave_300mm on DDS, {os.cpu_count()} CPUs, load average at start '
          f'{os.getloadavg()[0]:.1f}' + (f', with {" ".join(args.set)}' if args.set else ''))
    print('| hogs | scheduling | load | deadline misses | fresh commands | commanded '
          '| watchdog trips | z RMS (mm) | host steal (ms) | verdict | goals |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    results = []
    for hogs, normal, r in cases:
        figures = run_case(out, hogs, normal, r if args.repeat > 1 else 0, tuple(args.set))
        results.append(figures)
        print(_row(figures), flush=True)
    if args.repeat > 1:
        print('\nmedian of the rounds:')
        for f in _medians(results):
            print(_row(f))
    (out / 'bench_realtime.json').write_text(json.dumps(results, indent=2) + '\n')
    return 0


def _medians(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per case: the median of each figure over its rounds (failed rounds left out)."""
    rows = []
    for key in dict.fromkeys((f['hogs'], f['scheduling']) for f in results):
        runs = [f for f in results if (f['hogs'], f['scheduling']) == key and 'error' not in f
                and f.get('fresh') is not None and f.get('z_rms_m') is not None]
        if not runs:
            continue
        med = {k: float(np.median([f[k] for f in runs]))
               for k in ('load', 'deadline_misses', 'fresh', 'commanded', 'trips', 'z_rms_m',
                         'steal_s') if all(k in f for f in runs)}
        rows.append({**runs[0], **med, 'passed': all(f['passed'] for f in runs)})
    return rows


if __name__ == '__main__':
    raise SystemExit(main())
