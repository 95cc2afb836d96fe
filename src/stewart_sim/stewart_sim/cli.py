"""`stewart-sim`: the suite's orchestrator command line.

``stewart-sim run SCENARIO`` starts the plant, controller and trajectory nodes and the bag recorder
as separate processes (resolved as ``ros2 run`` does, DDS on loopback, a free ROS_DOMAIN_ID), shows
progress, stops when the trajectory reports completion, then writes the bag, the metrics table and
the figures into one run folder and prints where they are.

``stewart-sim demo`` exchanges every project message and service between two processes.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from stewart_sim.procs import NodeProcess, allocate_domain_id, ros_environment, start_node

__all__ = ['main', 'load_scenarios', 'RunResult', 'run_scenario']

FEEDFORWARD_MODELS = ('none', 'rigid', 'enhanced', 'exact')
# (package, executable, parameter section of the scenario file)
NODES = (('stewart_sim', 'plant', 'plant'), ('stewart_control', 'controller', 'controller'),
         ('stewart_sim', 'trajectory', 'trajectory'))


class RunError(RuntimeError):
    """A run could not complete; the message says which node and why."""


def _share(package: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package))


def load_scenarios(path: Path | None = None) -> dict[str, dict[str, Any]]:
    """Read the scenario table (default: the installed ``config/scenarios.yaml``)."""
    path = path or _share('stewart_sim') / 'config' / 'scenarios.yaml'
    with open(path, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, dict) or not data:
        raise RunError(f'{path}: no scenarios defined')
    return data


def _param_args(params: dict[str, Any]) -> list[str]:
    args: list[str] = []
    for key, value in params.items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(str(v) for v in value) + ']'
        else:
            text = str(value)
        args += ['-p', f'{key}:={text}']
    return ['--ros-args', *args] if args else []


def _apply_overrides(sections: dict[str, dict[str, Any]], overrides: list[str]) -> None:
    for item in overrides:
        key, sep, raw = item.partition('=')
        node, dot, name = key.partition('.')
        if not sep or not dot or node not in sections:
            raise RunError(f"--set {item!r}: expected NODE.PARAM=VALUE with NODE one of "
                           f"{', '.join(sections)}")
        sections[node][name] = yaml.safe_load(raw)


@dataclass
class RunResult:
    """Where a finished run put its products."""

    folder: Path
    bag: Path
    metrics_json: Path | None = None
    figures: list[Path] = field(default_factory=list)
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0


def run_scenario(scenario: str, out: Path, *, feedforward_model: str | None = None,
                 compensation: bool | None = None, realtime: bool = False,
                 overrides: list[str] | None = None, timeout_s: float = 600.0,
                 analyse: bool = True, quiet: bool = False) -> RunResult:
    """Run one scenario end to end (see module docstring); raise RunError on any failure."""
    scenarios = load_scenarios()
    if scenario not in scenarios:
        raise RunError(f"unknown scenario '{scenario}'; valid: {', '.join(scenarios)}")
    spec = scenarios[scenario]
    mode = 'realtime' if realtime else 'lockstep'
    sections = {name: dict(spec.get(name) or {}) for _, _, name in NODES}
    sections['recorder'] = dict(spec.get('recorder') or {})
    for name in ('plant', 'controller', 'trajectory'):
        sections[name].setdefault('timing_mode', mode)
    for name in ('controller', 'trajectory', 'recorder'):
        sections[name].setdefault('use_sim_time', True)
    if feedforward_model is not None:
        if feedforward_model not in FEEDFORWARD_MODELS:
            raise RunError(f"unknown feedforward model '{feedforward_model}'; valid: "
                           f"{', '.join(FEEDFORWARD_MODELS)}")
        sections['controller']['feedforward_model'] = feedforward_model
    if compensation is not None:
        sections['controller']['coupling_compensation'] = compensation
    _apply_overrides(sections, overrides or [])

    bag = out / 'bag'
    if bag.exists():
        raise RunError(f'{bag} exists already (bags are never overwritten): choose another '
                       '--out')
    out.mkdir(parents=True, exist_ok=True)
    (out / 'logs').mkdir(exist_ok=True)
    rec = sections['recorder']
    rec.setdefault('output', str(bag))
    rec.setdefault('log_time', 'header')  # bag log times = sim stamps: reproducible bags
    rec.setdefault('custom_data', [f'stewart/scenario={scenario}', f'stewart/timing_mode={mode}',
                                   f'stewart/neutral_height_m={_neutral_height_m()}'])
    # Lockstep: the plant integrates only once the controller and the recorder listen, so the
    # bag holds every step from t = 0.
    if mode == 'realtime':
        # The stepping thread at SCHED_FIFO 50 (as ros2_control's loop); refused -> a warning.
        sections['plant'].setdefault('realtime_priority', 50)
    if mode == 'lockstep':
        sections['plant'].setdefault('wait_for_subscribers', 2)       # controller + recorder
        sections['trajectory'].setdefault('wait_for_subscribers', 2)  # controller + recorder
        sections['controller'].setdefault('wait_for_subscribers', 2)  # plant + recorder
    domain, hold = allocate_domain_id() if 'ROS_DOMAIN_ID_FIXED' not in os.environ else (
        int(os.environ['ROS_DOMAIN_ID_FIXED']), None)
    env = ros_environment(domain_id=domain)
    # This process's own monitor node must be on the same (loopback) domain.
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env['ROS_AUTOMATIC_DISCOVERY_RANGE']
    (out / 'run.yaml').write_text(yaml.safe_dump(
        {'scenario': scenario, 'timing_mode': mode, 'ros_domain_id': domain,
         'parameters': sections}, sort_keys=False))

    def say(text: str) -> None:
        if not quiet:
            print(f'[stewart-sim] {text}', flush=True)

    say(f"scenario '{scenario}' ({spec.get('description', '')}), {mode}, "
        f'ROS_DOMAIN_ID={domain}, output {out}')
    procs: list[NodeProcess] = []
    wall0 = time.monotonic()
    result = RunResult(out, bag)
    try:
        procs.append(start_node('stewart_sim', 'recorder', _param_args(sections['recorder']),
                                env=env, log_path=out / 'logs' / 'recorder.log', name='recorder'))
        for package, exe, name in NODES:
            procs.append(start_node(package, exe, _param_args(sections[name]), env=env,
                                    log_path=out / 'logs' / f'{name}.log', name=name))
        result.sim_time_s = _monitor(procs, timeout_s, say)
    finally:
        # Stop the producers first, the recorder last, so the bag gets every message sent; of
        # the producers the plant first: it owns the clock and the watchdog, so nothing after
        # the end of the run can trip it (stopping the controller first left the plant
        # waiting for a command while the recorder still listened).
        for proc in procs[1:]:
            proc.stop()
        if procs:
            code = procs[0].stop(timeout_s=15.0)
            if code not in (0, -2, 130) and bag.exists():
                say(f'recorder exited with {code}; the bag may be incomplete')
        del hold
    result.wall_time_s = time.monotonic() - wall0
    say(f'simulated {result.sim_time_s:.2f} s in {result.wall_time_s:.1f} s wall; bag {bag}')
    if analyse:
        _analyse(result, say)
    return result


def _monitor(procs: list[NodeProcess], timeout_s: float, say: Any) -> float:
    """Spin a small status node until the trajectory is done; return the simulated time (s)."""
    import rclpy
    from rclpy.node import Node

    from stewart_control.topics import QOS_STATUS, TOPIC_PLANT_STATUS, TOPIC_TRAJECTORY_STATUS
    from stewart_interfaces.msg import PlantStatus, TrajectoryStatus

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('stewart_sim_orchestrator', context=context)
    state: dict[str, Any] = {'traj': None, 'plant': None}
    node.create_subscription(TrajectoryStatus, TOPIC_TRAJECTORY_STATUS,
                             lambda m: state.__setitem__('traj', m), QOS_STATUS)
    node.create_subscription(PlantStatus, TOPIC_PLANT_STATUS,
                             lambda m: state.__setitem__('plant', m), QOS_STATUS)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout_s
    last_print = 0.0
    try:
        while True:
            executor.spin_once(timeout_sec=0.05)
            for proc in procs:
                code = proc.poll()
                if code is not None:
                    raise RunError(f"node '{proc.name}' exited with code {code} during the run; "
                                   f'last log lines ({proc.log_path}):\n{proc.log_tail()}')
            traj: TrajectoryStatus | None = state['traj']
            plant: PlantStatus | None = state['plant']
            if traj is not None and traj.state == TrajectoryStatus.STATE_REFUSED:
                raise RunError(f'trajectory refused the profile: {traj.message}')
            if traj is not None and traj.state == TrajectoryStatus.STATE_DONE:
                return float(plant.sim_time_s) if plant is not None else float(traj.elapsed_s)
            now = time.monotonic()
            if now - last_print > 2.0:
                last_print = now
                if traj is not None and traj.duration_s > 0:
                    pct = 100.0 * traj.elapsed_s / traj.duration_s
                    rate = f', plant {plant.achieved_rate_hz:.0f} steps/s' if plant else ''
                    say(f'{traj.profile}: t = {traj.elapsed_s:.2f} / {traj.duration_s:.2f} s '
                        f'({pct:.0f} %){rate}')
                else:
                    say('waiting for the nodes to connect ...')
            if now > deadline:
                raise RunError(f'run did not finish within {timeout_s:.0f} s (wall)')
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _neutral_height_m() -> float:
    from stewart_model import default_platform

    return float(default_platform().neutral_height_m)


def _analyse(result: RunResult, say: Any) -> None:
    from stewart_sim import analysis

    try:
        metrics = analysis.write_report(result.bag, result.folder)
    except Exception as err:  # noqa: BLE001 - any analysis failure ends the run with its cause
        raise RunError(f'analysis of {result.bag} failed: {err}') from err
    result.metrics_json = result.folder / 'metrics.json'
    result.figures = [Path(p) for p in metrics.get('figures', [])]
    say(f'metrics: {result.metrics_json}')
    say(f'figures: {len(result.figures)} PNG in {result.folder}')
    say('metrics table:\n' + analysis.format_table(metrics))


def _record_rate(rate_hz: float) -> list[str]:
    return [f'recorder.max_rate_hz={rate_hz}'] if rate_hz > 0 else []


def _cmd_run(args: argparse.Namespace) -> int:
    stamp = _dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = Path(args.out) if args.out else Path('runs') / f'{stamp}_{args.scenario}'
    compensation = None if args.compensation is None else args.compensation == 'on'
    try:
        result = run_scenario(args.scenario, out, feedforward_model=args.feedforward_model,
                              compensation=compensation, realtime=args.realtime,
                              overrides=args.set + _record_rate(args.record_rate_hz),
                              timeout_s=args.timeout, analyse=not args.no_analysis)
    except RunError as err:
        print(f'stewart-sim run: {err}', file=sys.stderr)
        return 1
    print(f'run folder: {result.folder.resolve()}')
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import shutil

    from stewart_sim import analysis, results

    stamp = _dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    root = Path(args.out) if args.out else Path('runs') / f'sweep-{stamp}'
    models = args.models.split(',')
    comps = args.compensation.split(',')
    for model in models:
        if model not in FEEDFORWARD_MODELS:
            print(f"stewart-sim sweep: unknown model '{model}'; valid: "
                  f"{', '.join(FEEDFORWARD_MODELS)}", file=sys.stderr)
            return 1
    rows: list[dict[str, Any]] = []
    for scenario in args.scenarios:
        bags, labels = [], []
        for model in models:
            for comp in comps:
                folder = root / scenario / f'{model}_comp-{comp}'
                if not args.table_only:
                    print(f'[stewart-sim] sweep: {scenario}, feedforward {model}, '
                          f'compensation {comp}', flush=True)
                    try:
                        run_scenario(scenario, folder, feedforward_model=model,
                                     compensation=comp == 'on', overrides=args.set,
                                     timeout_s=args.timeout, quiet=True)
                    except RunError as err:
                        print(f'stewart-sim sweep: {scenario}/{model}/{comp}: {err}',
                              file=sys.stderr)
                        return 1
                if not (folder / 'metrics.json').is_file():
                    print(f'stewart-sim sweep: no {folder / "metrics.json"}', file=sys.stderr)
                    return 1
                metrics = json.loads((folder / 'metrics.json').read_text())
                rows.append(results.summarise(metrics, {
                    'scenario': scenario, 'feedforward_model': model, 'compensation': comp}))
                bags.append(folder / 'bag')
                labels.append(f'{model}, comp {comp}')
        if not (args.table_only and (root / f'compare_{scenario}.png').is_file()):
            analysis.compare_figure(bags, labels, root / f'compare_{scenario}.png')
    table = results.markdown_table(rows)
    (root / 'results.md').write_text(table + '\n')
    (root / 'results.json').write_text(json.dumps(rows, indent=2))
    print(table)
    print(f'sweep folder: {root.resolve()}')
    if args.update_docs:
        docs = Path(args.update_docs)
        docs.mkdir(parents=True, exist_ok=True)
        for png in root.glob('compare_*.png'):
            shutil.copy(png, docs / png.name)
        for scenario in args.scenarios:
            ref = root / scenario / f'enhanced_comp-{comps[0]}'
            for png in ref.glob('fig_*.png'):
                shutil.copy(png, docs / f'{scenario}_{png.name}')
        (docs / 'results.md').write_text(table + '\n')
        (docs / 'results.json').write_text(json.dumps(rows, indent=2))
        print(f'copied figures and tables to {docs}')
        if args.update_readme:
            section = [table, '']
            rel = os.path.relpath(docs, Path(args.update_readme).parent)
            for scenario in args.scenarios:
                section.append(f'**{scenario}** — paper Fig. {"3" if "heave" in scenario else "4"}'
                               ' a–d (enhanced feedforward, demanded dotted) and the comparison '
                               'across feedforward models:')
                section.append('')
                figs = [f'{scenario}_fig_{x}.png' for x in
                        ('a_pose', 'b_velocity', 'c_leg_forces', 'd_currents')]
                section.append(' '.join(f'![{f}]({rel}/{f})' for f in figs
                                        if (docs / f).exists()))
                section.append(f'![compare {scenario}]({rel}/compare_{scenario}.png)')
                section.append('')
            if not results.update_readme(Path(args.update_readme), '\n'.join(section)):
                print(f'stewart-sim sweep: no results markers in {args.update_readme}',
                      file=sys.stderr)
                return 1
            print(f'updated the Results section of {args.update_readme}')
    return 0


def _cmd_analyse(args: argparse.Namespace) -> int:
    from stewart_sim import analysis

    return int(analysis.main(args.analyse_args))


def _demo(args: argparse.Namespace) -> int:
    domain, _hold = allocate_domain_id()
    env = ros_environment(domain_id=domain)
    print(f'stewart-sim demo: ROS_DOMAIN_ID={domain}, '
          f'ROS_AUTOMATIC_DISCOVERY_RANGE={env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}', flush=True)
    talker = start_node('stewart_sim', 'interfaces_demo', ['talker'], env=env)
    listener = start_node('stewart_sim', 'interfaces_demo', ['listener', '--timeout',
                                                              str(args.timeout)], env=env)
    try:
        while listener.poll() is None:
            if talker.poll() is not None:
                print(f'stewart-sim demo: talker exited with {talker.poll()}', file=sys.stderr)
                return 1
            time.sleep(0.1)
        return listener.poll() or 0
    finally:
        listener.stop()
        talker.stop()


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the chosen sub-command."""
    parser = argparse.ArgumentParser(prog='stewart-sim', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='run a scenario: plant + controller + trajectory + recorder')
    run.add_argument('scenario', nargs='?', default='heave_300mm',
                     help='scenario name from config/scenarios.yaml (default heave_300mm)')
    run.add_argument('--out', help='run folder (default runs/<time>_<scenario>)')
    run.add_argument('--feedforward-model', choices=FEEDFORWARD_MODELS,
                     help='controller feedforward model (default: the controller default)')
    run.add_argument('--compensation', choices=('on', 'off'),
                     help='coupling compensation (default: the controller default)')
    run.add_argument('--realtime', action='store_true',
                     help='wall-clock timing instead of lockstep (not reproducible); the '
                     'plant steps at SCHED_FIFO priority 50 where permitted')
    run.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                     help='override a node parameter, e.g. --set trajectory.cycles=2')
    run.add_argument('--timeout', type=float, default=900.0, help='wall-time limit (s)')
    run.add_argument('--record-rate-hz', type=float, default=0.0,
                     help='decimate every recorded topic to at most this rate (Hz, sim time); '
                          '0 = record everything (the reference bags use 100)')
    run.add_argument('--no-analysis', action='store_true', help='skip metrics and figures')
    run.set_defaults(func=_cmd_run)
    sweep = sub.add_parser('sweep', help='run scenarios for each feedforward model and '
                           'compensation setting; write the comparison table and figures')
    sweep.add_argument('scenarios', nargs='*', default=['heave_300mm', 'roll_13deg'])
    sweep.add_argument('--models', default=','.join(FEEDFORWARD_MODELS),
                       help='comma-separated feedforward models')
    sweep.add_argument('--compensation', default='off,on', help='comma-separated on/off')
    sweep.add_argument('--out', help='sweep folder (default runs/sweep-<time>)')
    sweep.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    sweep.add_argument('--timeout', type=float, default=1800.0, help='per-run wall limit (s)')
    sweep.add_argument('--update-docs', metavar='DIR',
                       help='also copy the table and figures into DIR (e.g. docs/results)')
    sweep.add_argument('--table-only', action='store_true',
                       help='do not run: rebuild the table (and docs) from the runs in --out')
    sweep.add_argument('--update-readme', metavar='README',
                       help='with --update-docs: rewrite the Results section of README')
    sweep.set_defaults(func=_cmd_sweep)
    ana = sub.add_parser('analyse', help='analyse a bag (same as `ros2 run stewart_sim analyse`)',
                         add_help=False)
    ana.add_argument('analyse_args', nargs=argparse.REMAINDER)
    ana.set_defaults(func=_cmd_analyse)
    demo = sub.add_parser('demo', help='exchange every project message between two processes')
    demo.add_argument('--timeout', type=float, default=20.0, help='seconds to wait (s)')
    demo.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == '__main__':
    sys.exit(main())
