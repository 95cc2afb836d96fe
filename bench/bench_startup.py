"""Where a DDS run's start-up goes, and this tree's start-up beside an older tree's.

Issue #24 item 2: from ``stewart-sim run`` to the first lockstep step <= 3 s on a quiet
machine. Each round runs ``stewart-sim run SCENARIO --no-analysis`` once per tree, the trees
taking turns (so a host that slows down slows both alike), and reports per run:

* ``startup_s``: imports + spec + startup of its run.yaml ``timings_s`` (bench_engines'
  ``node_startup_s``);
* ``cpu_s``: CPU seconds (user + system, ``/proc/PID/stat``) each process of the run had
  used when stepping began (the orchestrator and each node), sampled every 50 ms (the
  sampler reads only the run's own processes: a few hundredths of a core);
* ``idle_core_s``: core-seconds the machine left idle between the start of the run and the
  first step (``/proc/stat``), i.e. how far the start-up is from being CPU-bound.

The older tree must have its own ``install/`` (``git worktree add DIR REV``, then its
``tools/bootstrap.sh``; a symlink to this tree's ``.venv`` will do). Nothing here is a test.

Run: ``python bench/bench_startup.py [--old DIR] [--rounds 5] [--json bench/results/startup.json]``
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))   # procfs beside this file

from procfs import descendants, program_name  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TICK_S = 1.0 / os.sysconf('SC_CLK_TCK')
SAMPLE_S = 0.05
NODES = ('plant', 'controller', 'trajectory', 'recorder')


def _tree_env(tree: Path) -> dict[str, str]:
    """Return the environment ``source TREE/tools/env.sh`` gives (a free ROS domain a run)."""
    done = subprocess.run(['bash', '-c', f'source {tree}/tools/env.sh >/dev/null && env -0'],
                          capture_output=True, check=True)
    env = dict(item.split('=', 1) for item in done.stdout.decode().split('\0') if '=' in item)
    for name in ('ROS_DOMAIN_ID', 'STEWART_ENV_DOMAIN_ID'):
        env.pop(name, None)
    return env


def _cpu_and_name(pid: int) -> tuple[float, str] | None:
    """CPU seconds (user + system) and the program's name ('' while it exits)."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii', errors='replace') as f:
            fields = f.read().rpartition(')')[2].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) * TICK_S, program_name(pid)


def _idle_and_total() -> tuple[int, int]:
    """Idle and total jiffies over all CPUs since boot (``/proc/stat``)."""
    with open('/proc/stat', encoding='ascii') as f:
        values = [int(v) for v in f.readline().split()[1:]]
    return values[3] + values[4], sum(values)


def one_run(tree: Path, env: dict[str, str], scenario: str) -> dict[str, Any]:
    """``stewart-sim run`` of ``tree`` (its environment), sampled; its start-up figures."""
    import yaml

    out = Path(tempfile.mkdtemp(prefix='bench_startup_')) / 'run'
    cpus = os.cpu_count() or 1
    trace: list[tuple[float, float]] = []          # (wall since start, idle core-s since last)
    cpu_at: dict[int, tuple[str, list[tuple[float, float]]]] = {}
    last = _idle_and_total()
    t0 = time.monotonic()
    proc = subprocess.Popen([str(tree / 'install/stewart_sim/bin/stewart-sim'), 'run', scenario,
                             '--no-analysis', '--out', str(out)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    while proc.poll() is None:
        time.sleep(SAMPLE_S)
        now = time.monotonic() - t0
        idle, total = _idle_and_total()
        trace.append((now, cpus * (idle - last[0]) / max(total - last[1], 1) * SAMPLE_S))
        last = (idle, total)
        for pid in descendants(proc.pid):
            got = _cpu_and_name(pid)
            if got is None:
                continue
            name, series = cpu_at.setdefault(pid, (got[1], []))
            if got[1]:                 # its latest program (a child forks, then execs), not
                name = got[1]          # the empty command line of a process that is exiting
            cpu_at[pid] = (name, series)
            series.append((now, got[0]))
    stderr = proc.stderr.read() if proc.stderr else ''
    if proc.returncode != 0:
        raise RuntimeError(f'{tree}: stewart-sim run failed:\n{stderr[-2000:]}')
    run = yaml.safe_load((out / 'run.yaml').read_text())
    shutil.rmtree(out.parent, ignore_errors=True)
    phases = run.get('timings_s', {})
    # From the orchestrator's start (Popen, above) to the first step.
    startup = sum(float(phases.get(k, 0.0)) for k in ('imports', 'spec', 'startup'))
    cpu: dict[str, float] = {}
    for name, series in cpu_at.values():
        before = [c for t, c in series if t <= startup]
        key = name if name in NODES else ('orchestrator' if name == 'stewart-sim' else None)
        if key and before:
            cpu[key] = round(cpu.get(key, 0.0) + before[-1], 3)
    return {'startup_s': round(startup, 3),
            'phases_s': {k: phases.get(k) for k in ('imports', 'spec', 'startup')},
            'cpu_s': cpu, 'cpu_total_s': round(sum(cpu.values()), 3),
            'idle_core_s': round(sum(i for t, i in trace if t <= startup), 3),
            'nodes': phases.get('nodes')}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--old', type=Path, help='an older tree with its own install/')
    parser.add_argument('--scenario', default='heave_300mm')
    parser.add_argument('--rounds', type=int, default=5)
    parser.add_argument('--json', type=Path)
    args = parser.parse_args()
    trees = {'new': ROOT}
    if args.old is not None:
        trees = {'old': args.old.resolve(), 'new': ROOT}
    envs = {name: _tree_env(tree) for name, tree in trees.items()}
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in trees}
    for r in range(args.rounds):
        for name, tree in trees.items():
            res = one_run(tree, envs[name], args.scenario)
            runs[name].append(res)
            print(f'round {r + 1} {name:3s}: start-up {res["startup_s"]:.2f} s, CPU by then '
                  f'{res["cpu_total_s"]:.2f} s {res["cpu_s"]}, idle cores '
                  f'{res["idle_core_s"]:.2f} core-s', flush=True)
    medians = {name: {
        'startup_s': statistics.median(r['startup_s'] for r in rs),
        'cpu_total_s': statistics.median(r['cpu_total_s'] for r in rs),
        'idle_core_s': statistics.median(r['idle_core_s'] for r in rs),
        'cpu_s': {k: statistics.median(r['cpu_s'].get(k, 0.0) for r in rs)
                  for k in ('orchestrator', *NODES)}} for name, rs in runs.items()}
    for name, m in medians.items():
        print(f'median {name}: start-up {m["startup_s"]:.2f} s (goal <= 3), CPU '
              f'{m["cpu_total_s"]:.2f} s {m["cpu_s"]}, idle {m["idle_core_s"]:.2f} core-s')
    result = {'scenario': args.scenario, 'trees': {k: str(v) for k, v in trees.items()},
              'date': time.strftime('%Y-%m-%d %H:%M'), 'load_average': os.getloadavg(),
              'cpus': os.cpu_count(), 'medians': medians, 'runs': runs}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
