"""The in-process engine on a whole scenario: real-time factor with and without the bag.

Times ``InProcessEngine.run`` (the cores and adapters built beforehand, as
``stewart-sim run`` builds them before stepping) on ``heave_300mm`` (exact plant, enhanced
feedforward, the scenario's recorded topics, 1 kHz): with the bag (``inprocess_realtime_factor``,
issue #24's goal >= 25x) and without (``inprocess_realtime_factor_no_bag``, >= 35x), on the
block path (the default; ``bag_thread``: the bag written in a thread of its own,
``run(bag_thread=True)``) and on the message path. With ``--old DIR`` (a built tree, e.g.
/work/old = main 8982067) the same runs of that tree take turns with ours, each round in a
fresh process of that tree (its own environment), so the machine's load slows both alike.
The wall-time split of the run (start-up, stepping, bag closing) is reported from
``InProcessResult.timings_s``. Each process first makes one run without the bag, untimed, so
the timed run is a warm one (what ``bench_engines.py``'s runs after its first, and a study
worker's runs, are): what is compared is the stepping and the bag, not loading the process.

Run: ``source tools/env.sh && python bench/bench_inprocess.py [--old /work/old]
[--repeats 3] [--no-message-path] [--json out.json]``. Nothing is asserted.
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
from typing import Any, Dict, List

#: Run in a tree's own environment: one timed run, its result as JSON on the last line.
_ONE_RUN = r'''
import json, sys, tempfile, shutil, time
from pathlib import Path
try:
    from stewart_sim.engines.inprocess import InProcessEngine
    from stewart_sim.engines.scenario import build_run_spec
except ImportError:                     # a tree from before the engines/ package (8982067)
    from stewart_sim.engine_inprocess import InProcessEngine
    from stewart_sim.scenario import build_run_spec
scenario, with_bag, path = sys.argv[1], sys.argv[2] == '1', sys.argv[3]
spec = build_run_spec(scenario, engine='inprocess')
t0 = time.perf_counter()
engine = InProcessEngine(spec)
startup = time.perf_counter() - t0
tmp = Path(tempfile.mkdtemp(prefix='bench_inprocess_'))
InProcessEngine(spec).run(None)         # warm: as a study worker's or bench_engines' later runs
engine = InProcessEngine(spec)
try:
    kw = {} if path == 'default' else {'path': path}
    if len(sys.argv) > 4 and sys.argv[4] == 'thread':
        kw['bag_thread'] = True
    r = engine.run(tmp / 'bag' if with_bag else None, **kw)
finally:
    shutil.rmtree(tmp, ignore_errors=True)
print(json.dumps({'sim_s': r.sim_time_s, 'wall_s': r.wall_time_s, 'startup_s': startup,
                  'timings_s': getattr(r, 'timings_s', {}), 'path': getattr(r, 'path', ''),
                  'messages': sum(r.messages.values())}))
'''


def one_run(tree: Path | None, scenario: str, with_bag: bool, path: str = 'default',
            writer: str = '') -> Dict[str, Any]:
    """One run in a fresh process of ``tree`` (None: this tree); its figures.

    ``writer``: ``thread`` for ``run(bag_thread=True)``, else the engine's default.
    """
    if tree is None:
        env = dict(os.environ)
        cmd = [sys.executable, '-c', _ONE_RUN]
    else:
        setup = tree / 'tools' / 'env.sh'
        env = dict(os.environ)
        for key in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'COLCON_PREFIX_PATH',
                    'VIRTUAL_ENV'):
            env.pop(key, None)
        cmd = ['bash', '-c', f'source {setup} >/dev/null && exec python -c "$0" "$@"', _ONE_RUN]
    done = subprocess.run([*cmd, scenario, '1' if with_bag else '0', path, writer], env=env,
                          capture_output=True, text=True, timeout=1800)
    if done.returncode != 0:
        raise RuntimeError(done.stdout[-2000:] + done.stderr[-3000:])
    r = json.loads(done.stdout.strip().splitlines()[-1])
    r['realtime_factor'] = r['sim_s'] / r['wall_s']
    return r


def measure(scenario: str = 'heave_300mm', repeats: int = 3, old: Path | None = None,
            message_path: bool = True) -> Dict[str, Any]:
    """Run rounds taking turns: ours with and without the bag (and the message path), the old."""
    cases = {'bag': (None, True, 'default', ''), 'no_bag': (None, False, 'default', ''),
             'bag_thread': (None, True, 'default', 'thread')}
    if message_path:
        cases.update({'messages_bag': (None, True, 'messages', ''),
                      'messages_no_bag': (None, False, 'messages', '')})
    if old is not None:
        cases.update({'old_bag': (old, True, 'default', ''),
                      'old_no_bag': (old, False, 'default', '')})
    samples: Dict[str, List[Dict[str, Any]]] = {k: [] for k in cases}
    load0 = os.getloadavg()
    for _ in range(repeats):
        for name, (tree, with_bag, path, writer) in cases.items():
            samples[name].append(one_run(tree, scenario, with_bag, path, writer))
    res: Dict[str, Any] = {'scenario': scenario, 'repeats': repeats,
                           'load_average': {'before': list(load0),
                                            'after': list(os.getloadavg())},
                           'samples': samples}
    for name, runs in samples.items():
        res[f'{name}_realtime_factor'] = statistics.median(r['realtime_factor'] for r in runs)
    res['inprocess_realtime_factor'] = res['bag_realtime_factor']
    res['inprocess_realtime_factor_no_bag'] = res['no_bag_realtime_factor']
    best = min(samples['bag'], key=lambda r: r['wall_s'])
    res['timings_s'] = best['timings_s']
    res['messages'] = best['messages']
    return res


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='heave_300mm')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--old', type=Path, default=None, help='a built older tree')
    parser.add_argument('--no-message-path', action='store_true',
                        help='only the block path (and the old tree)')
    parser.add_argument('--json', type=Path, default=None)
    args = parser.parse_args()
    t0 = time.perf_counter()
    res = measure(args.scenario, args.repeats, args.old, not args.no_message_path)
    res['wall_s'] = time.perf_counter() - t0
    for key, value in res.items():
        if key.endswith('realtime_factor') or key.endswith('realtime_factor_no_bag'):
            print(f'{key:40s} {value:6.1f}x')
    print(f'timings of the fastest bag run: {res["timings_s"]}; load {res["load_average"]}')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=2) + '\n')
    shutil.rmtree(Path(tempfile.gettempdir()) / 'bench_inprocess_', ignore_errors=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
