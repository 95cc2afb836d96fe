"""Where a lockstep step's CPU goes: per node process and thread, per simulated step.

Lockstep over DDS is bounded by what every process does per step on the machine's cores, not
by the steps themselves (docs/PERFORMANCE.md, *Lockstep over DDS against the ring*). This
bench runs ``stewart-sim run SCENARIO`` on the DDS engine and samples, every 0.1 s, each node
process's threads from ``/proc/<pid>/task/<tid>/{schedstat,status}``:

* CPU time, split into the node's main thread (its executor and callbacks: Python, the
  publish calls, the executor's take and dispatch) and Fast DDS's own threads (``dds.*``: the
  shared-memory receive thread, the event thread of the reliable protocol's timers);
* run-queue wait: time a thread was ready but had no core (on two cores, the cost of more
  runnable threads than cores);
* voluntary context switches (wake-ups) and involuntary ones (preemptions).

All per simulated step, over the stepping span (the samples where the plant's main thread woke
more than 300 times a second: it waits for a command every step; while importing or waiting at
its start gate it wakes at most 20 times a second), with the steps per wall second of the
run's ``run.yaml``.
Variants: ``full`` (the scenario as it records) and ``statuses_only`` (the recorder records
the three statuses only, so no per-step message goes to it: what the recorder's per-step
deliveries cost, and the most any batching of them could give; since the sixteenth session the
producers hand the recorder its messages in blocks, ``stewart_ros.blocks``, and the two are
within a few per cent). Each round also measures the
2-process raw-CDR ring of ``bench_ring.py`` (the ceiling #24 compares lockstep with), so both
variants are reported over it from the same minutes. Interleaved, ``--repeats`` rounds.

Beside them, the nodes' Python message path without DDS (``message_path_us``): the in-process
engine's message loop in this process, every recorded topic built as the node processes build
it, timed per adapter (median of 3 runs). The plant's and the
controller's are on the lockstep critical path whatever the transport: a lockstep with one
message per step each way could at best take a ring round plus both of them. Each round also
measures that ring: the same 2-process ring whose two processes spend the plant's and the
controller's path times of CPU on each message before answering (``--work-us``).
Nothing here is a test; wall-clock figures depend on the machine's load.

Run: ``source tools/env.sh && python bench/bench_lockstep_cpu.py [--scenario heave_300mm]
[--repeats 2] [--json bench/results/lockstep_cpu.json]``.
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
from typing import Any, Sequence

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ring import measure_ring  # noqa: E402
from procfs import descendants, program_name  # noqa: E402

from stewart_ros.hops import THREAD_NAME as HOPS_THREAD  # noqa: E402
NODES = ('plant', 'controller', 'trajectory', 'recorder')
STATUSES = '["/plant/status","/controller/status","/trajectory/status"]'
VARIANTS = {'full': [], 'statuses_only': ['--set', f'recorder.topics={STATUSES}']}
SAMPLE_S = 0.1
#: A sample counts as stepping when the plant's main and hop threads woke at least this often
#: (1/s).
STEPPING_WAKEUPS_PER_S = 300.0


def _node_pids(root: int) -> dict[str, int]:
    """``{node: pid}`` of the run's node processes."""
    found = {}
    for pid in descendants(root):
        name = program_name(pid)
        if name in NODES:
            found[name] = pid
    return found


def _threads(node: str, pid: int) -> dict[tuple[str, str], list[int]]:
    """``{(node, group): [cpu_ns, runqueue_wait_ns, voluntary, involuntary]}`` summed per group.

    Groups: ``main`` (the thread whose id is the pid), ``dds`` (Fast DDS's ``dds.*`` threads),
    ``hops`` (the lockstep hop thread, ``stewart_ros.hops``), ``other``.
    """
    out: dict[tuple[str, str], list[int]] = {}
    try:
        tids = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return out
    for tid in tids:
        base = f'/proc/{pid}/task/{tid}'
        try:
            cpu, wait, _ = (int(x) for x in Path(f'{base}/schedstat').read_text().split())
            status = dict(line.split(':\t', 1) for line in
                          Path(f'{base}/status').read_text().splitlines() if ':\t' in line)
            comm = Path(f'{base}/comm').read_text().strip()
        except (OSError, ValueError):
            continue
        group = ('main' if int(tid) == pid else 'dds' if comm.startswith('dds.')
                 else 'hops' if comm == HOPS_THREAD else 'other')
        row = out.setdefault((node, group), [0, 0, 0, 0])
        for i, v in enumerate((cpu, wait, int(status['voluntary_ctxt_switches']),
                               int(status['nonvoluntary_ctxt_switches']))):
            row[i] += v
    return out


def _sample(pids: dict[str, int]) -> dict[tuple[str, str], list[int]]:
    snap: dict[tuple[str, str], list[int]] = {}
    for node, pid in pids.items():
        snap.update(_threads(node, pid))
    return snap


def measure(scenario: str, variant: str) -> dict[str, Any]:
    """One DDS run of ``scenario``; per node and thread group, costs per simulated step."""
    import yaml

    from stewart_sim.engines.procs import resolve_executable, ros_environment

    out = Path(tempfile.mkdtemp(prefix='bench_lockstep_cpu_')) / 'run'
    env = ros_environment()
    env.pop('ROS_DOMAIN_ID', None)               # a free domain of the run's own
    cmd = [str(resolve_executable('stewart_sim', 'stewart-sim')), 'run', scenario, '--out',
           str(out), '--no-analysis', *VARIANTS[variant]]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    samples: list[tuple[float, dict[tuple[str, str], list[int]]]] = []
    pids: dict[str, int] = {}
    while proc.poll() is None:
        if len(pids) < len(NODES):
            pids = _node_pids(proc.pid)
        else:
            samples.append((time.monotonic(), _sample(pids)))
        time.sleep(SAMPLE_S)
    log = proc.stdout.read().decode(errors='replace') if proc.stdout else ''
    if proc.returncode != 0:
        raise RuntimeError(f'{variant}: stewart-sim exited {proc.returncode}:\n{log[-2000:]}')
    run = yaml.safe_load((out / 'run.yaml').read_text())
    shutil.rmtree(out.parent, ignore_errors=True)
    steps_per_s = round(run['end_time_s'] * run['step_rate_hz']) / run['stepping_wall_s']
    return {'variant': variant, 'steps_per_s': steps_per_s,
            **_per_step(samples, steps_per_s)}


def _per_step(samples: list[tuple[float, dict[tuple[str, str], list[int]]]],
              steps_per_s: float) -> dict[str, Any]:
    """Difference the first and last stepping samples; divide by the steps between them."""
    def wakeups(snap: dict[tuple[str, str], list[int]]) -> int:
        # The plant's step waits: in its hop thread (compiled hops) or its main thread.
        return sum(snap[k][2] for k in (('plant', 'main'), ('plant', 'hops')) if k in snap)

    busy = [i for i in range(1, len(samples))
            if ('plant', 'main') in samples[i][1] and ('plant', 'main') in samples[i - 1][1]
            and (wakeups(samples[i][1]) - wakeups(samples[i - 1][1]))
            / (samples[i][0] - samples[i - 1][0]) > STEPPING_WAKEUPS_PER_S]
    if len(busy) < 4:
        raise RuntimeError('the run stepped for less than 0.4 s of samples: nothing to measure')
    first, last = busy[1] - 1, busy[-2]        # trim the ramp at either end
    (t0, a), (t1, b) = samples[first], samples[last]
    steps = steps_per_s * (t1 - t0)
    rows = {}
    for k in sorted(b):
        if k in a:
            d = [y - x for x, y in zip(a[k], b[k])]
            rows[f'{k[0]}.{k[1]}'] = {'cpu_us': d[0] / steps * 1e-3,
                                      'runqueue_wait_us': d[1] / steps * 1e-3,
                                      'wakeups': d[2] / steps, 'preemptions': d[3] / steps}
    total = sum(r['cpu_us'] for r in rows.values())
    return {'span_s': t1 - t0, 'threads': rows, 'cpu_us_per_step': total,
            'cores_in_use': total * 1e-6 * steps_per_s}


def message_path_us(scenario: str) -> dict[str, float]:
    """Per step, the wall time [us] of each adapter's message path, in this process.

    The in-process engine's own message loop (``path='messages'``), writing the scenario's bag
    to a scratch folder so that the adapters build every recorded topic as the node processes
    do; each adapter's entry points are timed (the bag writes between them are not).
    """
    from stewart_sim.engines.inprocess import InProcessEngine
    from stewart_sim.engines.scenario import build_run_spec

    engine = InProcessEngine(build_run_spec(scenario, engine='inprocess'))
    spent = {'plant': 0.0, 'controller': 0.0, 'trajectory': 0.0}

    def timed(node: str, call: Any) -> Any:
        def run(*args: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return call(*args)
            finally:
                spent[node] += time.perf_counter() - t0
        return run

    plant, ctrl, traj = engine.plant, engine.controller, engine.trajectory
    # Instance attributes shadow the methods the engine's loop calls.
    plant.on_lockstep_command = timed('plant', plant.on_lockstep_command)
    ctrl.on_lockstep_demand = timed('controller', ctrl.on_lockstep_demand)
    ctrl.on_lockstep_legs = timed('controller', ctrl.on_lockstep_legs)
    traj.on_tick = timed('trajectory', traj.on_tick)
    scratch = Path(tempfile.mkdtemp(prefix='bench_message_path_'))
    try:
        result = engine.run(scratch / 'bag', path='messages')
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {node: t / result.steps * 1e6 for node, t in spent.items()}


def _print(results: list[dict[str, Any]]) -> None:
    for r in results:
        print(f"\n{r['variant']}: {r['steps_per_s']:.0f} steps/s, {r['cpu_us_per_step']:.0f} us "
              f"CPU per step, {r['cores_in_use']:.2f} cores in use (span {r['span_s']:.1f} s)")
        print(f"  {'thread group':22s} {'cpu us':>7s} {'rq-wait us':>10s} {'wakeups':>8s} "
              f"{'preempt':>8s}   (per step)")
        for name, row in r['threads'].items():
            if row['cpu_us'] >= 1.0:
                print(f"  {name:22s} {row['cpu_us']:7.1f} {row['runqueue_wait_us']:10.1f} "
                      f"{row['wakeups']:8.2f} {row['preemptions']:8.2f}")


def _medians(results: list[dict[str, Any]], rings: list[float], busy_rings: list[float],
             paths: dict[str, float]) -> dict[str, Any]:
    """Medians per variant, each over the ring of the same minutes, and the two bounds."""
    out: dict[str, Any] = {}
    for variant in VARIANTS:
        rows = [r for r in results if r['variant'] == variant]
        out[variant] = {k: statistics.median(r[k] for r in rows)
                        for k in ('steps_per_s', 'cpu_us_per_step', 'cores_in_use')}
    out['statuses_only_over_full'] = (out['statuses_only']['steps_per_s']
                                      / out['full']['steps_per_s'])
    ring = out['ring_2proc_raw_events_rounds_per_s'] = statistics.median(rings)
    for variant in VARIANTS:
        out[f'{variant}_over_ring2'] = out[variant]['steps_per_s'] / ring
    out['message_path_us'] = paths
    # One message each way per step, nothing else on DDS: a ring round plus both paths.
    floor_s = 1.0 / ring + (paths['plant'] + paths['controller']) * 1e-6
    out['one_message_each_way_bound_over_ring2'] = 1.0 / floor_s / ring
    busy = out['ring_2proc_with_message_paths_rounds_per_s'] = statistics.median(busy_rings)
    out['one_message_each_way_measured_over_ring2'] = busy / ring
    return out


def _print_medians(m: dict[str, Any]) -> None:
    print(f"\nmedians: full {m['full']['steps_per_s']:.0f} steps/s, statuses only "
          f"{m['statuses_only']['steps_per_s']:.0f} steps/s (x{m['statuses_only_over_full']:.2f})"
          f"; 2-process raw ring {m['ring_2proc_raw_events_rounds_per_s']:.0f} rounds/s (full "
          f"x{m['full_over_ring2']:.2f}, statuses only x{m['statuses_only_over_ring2']:.2f}); a "
          "ring round plus the plant's and the controller's message paths: "
          f"x{m['one_message_each_way_bound_over_ring2']:.2f} (computed), "
          f"x{m['one_message_each_way_measured_over_ring2']:.2f} (that ring measured, "
          f"{m['ring_2proc_with_message_paths_rounds_per_s']:.0f} rounds/s); "
          f"load {os.getloadavg()[0]:.2f}")


def _rounds(scenario: str, repeats: int, paths: dict[str, float]
            ) -> tuple[list[dict[str, Any]], list[float], list[float]]:
    """``repeats`` rounds, each: the bare ring, the ring with the paths, both variants."""
    results, rings, busy_rings = [], [], []
    for _ in range(repeats):
        rings.append(measure_ring(2, 3.0, raw=True, executor='events_until',
                                  repeats=1)['rounds_per_s'])
        busy_rings.append(measure_ring(2, 3.0, raw=True, executor='events_until', repeats=1,
                                       work_us=(paths['plant'], paths['controller']))[
                                           'rounds_per_s'])
        print(f'ring_2proc_raw_events: {rings[-1]:.0f} rounds/s, with the message paths: '
              f'{busy_rings[-1]:.0f}', file=sys.stderr)
        for variant in VARIANTS:
            results.append(measure(scenario, variant))
            print(f"{variant}: {results[-1]['steps_per_s']:.0f} steps/s", file=sys.stderr)
    return results, rings, busy_rings


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--scenario', default='heave_300mm')
    parser.add_argument('--repeats', type=int, default=2, help='interleaved rounds (>= 1)')
    parser.add_argument('--json', type=Path, help='write the results here')
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error('--repeats must be >= 1')
    # Median of 3 runs per adapter: a process's first run can read up to 1.6x the others.
    runs = [message_path_us(args.scenario) for _ in range(3)]
    paths = {node: statistics.median(r[node] for r in runs) for node in runs[0]}
    print('message path without DDS [us per step]: ' + ', '.join(
        f'{node} {us:.1f}' for node, us in paths.items()), file=sys.stderr)
    results, rings, busy_rings = _rounds(args.scenario, args.repeats, paths)
    _print(results)
    medians = _medians(results, rings, busy_rings, paths)
    _print_medians(medians)
    if args.json:
        args.json.write_text(json.dumps(
            {'scenario': args.scenario, 'when': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
             'load_average': os.getloadavg(), 'cpus': os.cpu_count(), 'medians': medians,
             'ring_2proc_raw_events_rounds_per_s': rings,
             'ring_2proc_with_message_paths_rounds_per_s': busy_rings, 'runs': results},
            indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
