"""`stewart-sim`: the suite's command line — run scenarios, sweeps, analyses.

``stewart-sim run SCENARIO`` runs plant, controller and trajectory in lockstep (or realtime)
on one of two engines that write the same bag: ``--engine dds`` (the default: separate node
processes on DDS, resolved as ``ros2 run`` does, loopback only, a domain of the run's own) or
``--engine inprocess`` (the same cores stepped in this process, no DDS; for speed and studies).
It writes the bag, ``run.yaml`` (what was run), ``metrics.json``/``.csv`` and the figures into
one run folder and prints where they are.

``stewart-sim sweep`` runs the scenarios for every feedforward model and compensation setting
(in-process by default) and writes the comparison table and figures.

Every run ends with a *verdict* (:mod:`stewart_sim.verdict`): saturation, watchdog trips,
rejected commands, legs beyond their stroke and, on the DDS engine, realtime deadline misses and
messages the recorder lost, against the scenario's bounds. Exit codes of ``run``: 0 = the run
finished and passed its verdict; 1 = the run could not complete (the message says why);
2 = bad command line; 3 = the run finished but its verdict failed (the summary says which
bound; ``verdict.json`` in the run folder).

``stewart-sim perturb`` draws an as-built platform file (:mod:`stewart_sim.perturb_cli`),
``stewart-sim calibrate BAG`` identifies one from a bag (:mod:`stewart_sim.calibrate_cli`),
``stewart-sim study SPEC`` runs a Monte Carlo robustness study (:mod:`stewart_sim.study`).
``stewart-sim analyse BAG`` is the bag analysis (same as ``ros2 run stewart_sim analyse``).
``stewart-sim bag recover BAG`` makes the bag of a killed recorder readable again and reports
what was lost; ``stewart-sim bag info BAG`` lists its topics and message counts.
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
from typing import Any, Sequence

from stewart_sim.procs import allocate_domain_id, ros_environment, start_node
from stewart_sim.scenario import (DEFAULT_STALL_ABORT_S, DEFAULT_TIMEOUT_S, ENGINES, RunError,
                                  ScenarioError, build_run_spec, load_scenarios,
                                  resolve_portable_path)

__all__ = ['main', 'load_scenarios', 'RunResult', 'RunError', 'run_scenario',
           'FEEDFORWARD_MODELS', 'EXIT_OK', 'EXIT_RUN_FAILED', 'EXIT_BAD_COMMAND_LINE']

#: Exit codes of ``run`` and ``sweep`` (README "Exit codes"; 3 is
#: :data:`stewart_sim.verdict.EXIT_VERDICT_FAILED`). A bad command line (unknown scenario, a
#: malformed or refused ``--set``, an existing ``--out`` bag) is 2, as argparse's own errors.
EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_COMMAND_LINE = 2

from stewart_control.controller import FEEDFORWARD_MODELS  # noqa: E402 - the one definition

#: The sweep's default ladder (the README's results table); ``enhanced_paper`` (the paper's
#: eqs 26-27 as printed, docs/MODEL.md) on request with ``--models``.
SWEEP_MODELS = tuple(m for m in FEEDFORWARD_MODELS if m != 'enhanced_paper')


@dataclass
class RunResult:
    """Where a finished run put its products."""

    folder: Path
    bag: Path
    engine: str = 'dds'
    metrics_json: Path | None = None
    figures: list[Path] = field(default_factory=list)
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    steps: int = 0
    verdict: Any = None          # stewart_sim.verdict.Verdict


def run_scenario(scenario: str, out: Path, *, engine: str = 'dds', realtime: bool = False,
                 feedforward_model: str | None = None, compensation: bool | None = None,
                 plant_params: str | None = None, controller_params: str | None = None,
                 overrides: Sequence[str] = (), record_rate_hz: float = 0.0,
                 record_topics: Sequence[str] | None = None,
                 timeout_s: float = DEFAULT_TIMEOUT_S,
                 stall_abort_s: float = DEFAULT_STALL_ABORT_S, domain_id: int | None = None,
                 analyse: bool = True, quiet: bool = False) -> RunResult:
    """Run one scenario end to end (see the module docstring); raise RunError on any failure."""
    def say(text: str) -> None:
        if not quiet:
            print(f'[stewart-sim] {text}', flush=True)

    spec = build_run_spec(scenario, engine=engine, realtime=realtime,
                          feedforward_model=feedforward_model, compensation=compensation,
                          plant_params=plant_params, controller_params=controller_params,
                          overrides=overrides, record_rate_hz=record_rate_hz,
                          record_topics=record_topics)
    bag = out / 'bag'
    if bag.exists():
        raise ScenarioError(f'{bag} exists already (bags are never overwritten): choose another '
                       '--out')
    out.mkdir(parents=True, exist_ok=True)
    from stewart_sim.engine_dds import write_run_yaml

    write_run_yaml(spec, out, {})
    result = RunResult(out, bag, engine)
    if engine == 'dds':
        from stewart_sim.engine_dds import run_dds

        dds = run_dds(spec, out, say, timeout_s=timeout_s, stall_abort_s=stall_abort_s,
                      domain_id=domain_id)
        result.sim_time_s, result.wall_time_s, result.steps = (dds.sim_time_s, dds.wall_time_s,
                                                                dds.steps)
        live: dict[str, Any] | None = dds.live_facts()
        write_run_yaml(spec, out, {'ros_domain_id': dds.domain_id, 'wall_time_s':
                                   round(dds.wall_time_s, 3), 'stepping_wall_s':
                                   round(dds.stepping_wall_s, 3), 'stalls': dds.stalls,
                                   'counters': dds.counters, 'dropped': dds.dropped})
        if dds.stepping_wall_s > 0:
            say(f'lockstep over DDS: {dds.steps / dds.stepping_wall_s:.0f} steps per wall second '
                f'once stepping ({dds.stepping_wall_s:.1f} s of the {dds.wall_time_s:.1f} s run)')
    else:
        from stewart_sim.engine_inprocess import run_inprocess

        say(f"scenario '{spec.scenario}' ({spec.description}), lockstep, engine inprocess, "
            f'output {out}')
        log_path = out / 'logs' / 'inprocess.log'
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, 'w', encoding='utf-8') as log:
            ip = run_inprocess(spec, bag, lambda node, level, text: log.write(
                f'[{level.upper()}] [{node}] {text}\n'))
        result.sim_time_s, result.wall_time_s, result.steps = (ip.sim_time_s, ip.wall_time_s,
                                                                ip.steps)
        live = None
        write_run_yaml(spec, out, {'wall_time_s': round(ip.wall_time_s, 3)})
    rate = result.steps / result.wall_time_s if result.wall_time_s > 0 else 0.0
    say(f'simulated {result.sim_time_s:.3f} s ({result.steps} steps) in '
        f'{result.wall_time_s:.1f} s wall ({rate:.0f} steps/s, '
        f'{result.sim_time_s / max(result.wall_time_s, 1e-9):.2f}x real time); bag {bag}')
    if analyse:
        _analyse(result, say)
    result.verdict = _judge(spec, result, live)
    say(result.verdict.summary())
    return result


def _judge(spec: Any, result: RunResult, live: dict[str, Any] | None) -> Any:
    from stewart_sim import verdict

    try:
        facts = verdict.bag_facts(result.bag, resolve_portable_path(
            spec.custom_data['stewart/plant_params']))
    except Exception as err:  # noqa: BLE001 - a bag the verdict cannot read fails the run
        raise RunError(f'verdict: cannot read {result.bag}: {err}') from err
    v = verdict.judge(spec.verdict, facts, live)
    v.write(result.folder / 'verdict.json')
    return v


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


def _cmd_run(args: argparse.Namespace) -> int:
    stamp = _dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = Path(args.out) if args.out else Path('runs') / f'{stamp}_{args.scenario}'
    compensation = None if args.compensation is None else args.compensation == 'on'
    try:
        result = run_scenario(args.scenario, out, engine=args.engine, realtime=args.realtime,
                              feedforward_model=args.feedforward_model,
                              compensation=compensation, plant_params=args.plant_params,
                              controller_params=args.controller_params, overrides=args.set,
                              record_rate_hz=args.record_rate_hz, timeout_s=args.timeout,
                              stall_abort_s=args.stall_abort, domain_id=args.domain_id,
                              analyse=not args.no_analysis)
    except ScenarioError as err:
        print(f'stewart-sim run: {err}', file=sys.stderr)
        return EXIT_BAD_COMMAND_LINE
    except RunError as err:
        print(f'stewart-sim run: {err}', file=sys.stderr)
        return EXIT_RUN_FAILED
    print(f'run folder: {result.folder.resolve()}')
    if result.verdict is not None and not result.verdict.passed:
        from stewart_sim.verdict import EXIT_VERDICT_FAILED

        failed = '; '.join(c.line().removeprefix('FAIL ') for c in result.verdict.failures)
        print(f'stewart-sim run: the run finished but failed its verdict: {failed}',
              file=sys.stderr)
        return EXIT_VERDICT_FAILED
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import shutil

    from stewart_sim import analysis, results

    stamp = _dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    root = Path(args.out) if args.out else Path('runs') / f'sweep-{stamp}'
    models = args.models.split(',')
    comps = args.compensations.split(',')
    for comp in comps:
        if comp not in ('off', 'on'):
            print(f"stewart-sim sweep: --compensations takes off and/or on, got '{comp}'",
                  file=sys.stderr)
            return EXIT_BAD_COMMAND_LINE
    for model in models:
        if model not in FEEDFORWARD_MODELS:
            print(f"stewart-sim sweep: unknown model '{model}'; valid: "
                  f"{', '.join(FEEDFORWARD_MODELS)}", file=sys.stderr)
            return EXIT_BAD_COMMAND_LINE
    rows: list[dict[str, Any]] = []
    for scenario in args.scenarios:
        bags, labels, compensated = [], [], []
        for model in models:
            for comp in comps:
                folder = root / scenario / f'{model}_comp-{comp}'
                if not args.table_only:
                    print(f'[stewart-sim] sweep: {scenario}, feedforward {model}, '
                          f'compensation {comp}', flush=True)
                    try:
                        run = run_scenario(scenario, folder, engine=args.engine,
                                           feedforward_model=model, compensation=comp == 'on',
                                           overrides=args.set,
                                           record_rate_hz=args.record_rate_hz,
                                           timeout_s=args.timeout, quiet=True)
                        if run.verdict is not None and not run.verdict.passed:
                            print(f'stewart-sim sweep: {scenario}/{model}/{comp}: '
                                  + run.verdict.summary().splitlines()[0], file=sys.stderr)
                    except RunError as err:
                        print(f'stewart-sim sweep: {scenario}/{model}/{comp}: {err}',
                              file=sys.stderr)
                        return (EXIT_BAD_COMMAND_LINE if isinstance(err, ScenarioError)
                                else EXIT_RUN_FAILED)
                if not (folder / 'metrics.json').is_file():
                    print(f'stewart-sim sweep: no {folder / "metrics.json"}', file=sys.stderr)
                    return 1
                metrics = json.loads((folder / 'metrics.json').read_text())
                rows.append(results.summarise(metrics, {
                    'scenario': scenario, 'feedforward_model': model, 'compensation': comp}))
                bags.append(folder / 'bag')
                labels.append(f'{model}, comp {comp}')
                compensated.append(comp == 'on')
        if not (args.table_only and (root / f'compare_{scenario}.png').is_file()):
            analysis.compare_figure(bags, labels, root / f'compare_{scenario}.png',
                                    compensated=compensated)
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


def _cmd_bag(args: argparse.Namespace) -> int:
    from stewart_sim import bag_io

    try:
        if args.action == 'recover':
            report = bag_io.recover_bag(args.bag, keep_original=not args.discard_damaged)
            print(report.describe())
        else:
            path = Path(args.bag)
            if path.is_dir() and not (path / 'metadata.yaml').exists():
                print(f'{path}: no metadata.yaml (its recorder was killed?); run '
                      f'`stewart-sim bag recover {path}` first', file=sys.stderr)
                return 1
            topics = bag_io.bag_topics(path)
            width = max((len(t) for t in topics), default=5)
            for topic, info in sorted(topics.items()):
                print(f'{topic:<{width}}  {info.message_count:>8}  {info.msgtype}')
            print(f'{sum(i.message_count for i in topics.values())} messages on '
                  f'{len(topics)} topics')
    except bag_io.BagError as err:
        print(f'stewart-sim bag {args.action}: {err}', file=sys.stderr)
        return 1
    return 0


def _scenario_names() -> str:
    try:
        return ', '.join(load_scenarios())
    except RunError:
        return '(none installed)'


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults shown, descriptions kept as written."""


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``stewart-sim`` (every ``--help`` shows defaults)."""
    parser = argparse.ArgumentParser(prog='stewart-sim', description=__doc__,
                                     formatter_class=_Formatter)
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    names = _scenario_names()
    run = sub.add_parser('run', help='run one scenario and analyse its bag',
                         formatter_class=_Formatter,
                         description=f'Run one scenario. Scenarios: {names}.')
    run.add_argument('scenario', nargs='?', default='heave_300mm', metavar='SCENARIO',
                     help=f'scenario from config/scenarios.yaml: {names}')
    run.add_argument('--engine', choices=ENGINES, default='dds',
                     help='dds: node processes on DDS (as users run them); inprocess: the '
                     'same cores in this process, no DDS (same bag, faster)')
    run.add_argument('--out', help='run folder (default runs/<time>_<scenario>)')
    run.add_argument('--feedforward-model', choices=FEEDFORWARD_MODELS,
                     help='controller feedforward model (default: the controller default)')
    run.add_argument('--compensation', choices=('on', 'off'),
                     help='coupling compensation (default: the controller default)')
    run.add_argument('--plant-params', metavar='YAML',
                     help='platform file the plant simulates (e.g. an as-built platform; '
                     'default: the installed platform.yaml)')
    run.add_argument('--controller-params', metavar='YAML',
                     help='platform file the controller believes in (nominal or calibrated; '
                     'default: the installed platform.yaml)')
    run.add_argument('--realtime', action='store_true',
                     help='wall-clock timing instead of lockstep (dds engine; not reproducible); '
                     'the plant steps at SCHED_FIFO priority 50 where permitted')
    run.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                     help='override a node parameter, e.g. --set trajectory.cycles=2 '
                     '(NODE: plant, controller, trajectory, recorder)')
    run.add_argument('--record-rate-hz', type=float, default=0.0,
                     help='decimate every recorded topic to at most this rate (Hz, sim time); '
                          '0 = record everything (the reference bags use 100)')
    run.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT_S,
                     help='wall-time limit of the run (s)')
    run.add_argument('--stall-abort', type=float, default=DEFAULT_STALL_ABORT_S,
                     help='lockstep: end the run with an error when a peer is late this long '
                     '(s, wall clock)')
    run.add_argument('--domain-id', type=int, default=None,
                     help='ROS_DOMAIN_ID of the run (dds engine); default: the ROS_DOMAIN_ID '
                     'you exported, else a free one')
    run.add_argument('--no-analysis', action='store_true', help='skip metrics and figures')
    run.set_defaults(func=_cmd_run)
    sweep = sub.add_parser('sweep', formatter_class=_Formatter,
                           help='run scenarios for each feedforward model and compensation '
                           'setting; write the comparison table and figures')
    sweep.add_argument('scenarios', nargs='*', default=['heave_300mm', 'roll_13deg'],
                       metavar='SCENARIO', help=f'scenarios to run: {names}')
    sweep.add_argument('--engine', choices=ENGINES, default='inprocess',
                       help='engine of every run (inprocess: fast; dds: node processes)')
    sweep.add_argument('--models', default=','.join(SWEEP_MODELS),
                       help='comma-separated feedforward models, of: '
                       + ', '.join(FEEDFORWARD_MODELS))
    sweep.add_argument('--compensations', default='off,on',
                       help='comma-separated coupling-compensation settings (off, on)')
    sweep.add_argument('--out', help='sweep folder (default runs/sweep-<time>)')
    sweep.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                       help='override a node parameter in every run')
    sweep.add_argument('--record-rate-hz', type=float, default=0.0,
                       help='decimate every recorded topic to at most this rate (Hz)')
    sweep.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT_S,
                       help='wall-time limit of each run (s)')
    sweep.add_argument('--update-docs', metavar='DIR',
                       help='also copy the table and figures into DIR (e.g. docs/results)')
    sweep.add_argument('--table-only', action='store_true',
                       help='do not run: rebuild the table (and docs) from the runs in --out')
    sweep.add_argument('--update-readme', metavar='README',
                       help='with --update-docs: rewrite the Results section of README')
    sweep.set_defaults(func=_cmd_sweep)
    # Sub-commands with a module of their own (each adds its parser and its dispatch).
    from stewart_sim import calibrate_cli, perturb_cli, study
    for command in (perturb_cli, calibrate_cli, study):
        command.add_parser(sub, _Formatter)
    sub.add_parser('analyse', help='analyse a bag (`stewart-sim analyse --help` for options; '
                   'same as `ros2 run stewart_sim analyse`)', add_help=False)
    bag = sub.add_parser('bag', formatter_class=_Formatter,
                         help='bag tools: recover the bag of a killed recorder, list a bag')
    bag.add_argument('action', choices=('recover', 'info'),
                     help='recover: write a complete MCAP and metadata.yaml from what a killed '
                     'recorder left, and report what was lost; info: topics and counts')
    bag.add_argument('bag', metavar='BAG', help='bag directory')
    bag.add_argument('--discard-damaged', action='store_true',
                     help='recover: delete the damaged MCAP instead of keeping it as '
                     '<name>.mcap.damaged')
    bag.set_defaults(func=_cmd_bag)
    demo = sub.add_parser('demo', formatter_class=_Formatter,
                          help='exchange every project message between two processes')
    demo.add_argument('--timeout', type=float, default=20.0, help='seconds to wait (s)')
    demo.set_defaults(func=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the chosen sub-command."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == 'analyse':
        from stewart_sim import analysis

        return int(analysis.main(argv[1:]))   # its own parser, its own --help
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == '__main__':
    sys.exit(main())
