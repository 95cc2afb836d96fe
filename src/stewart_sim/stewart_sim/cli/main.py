"""`stewart-sim`: the suite's command line — run scenarios, sweeps, analyses.

``stewart-sim run SCENARIO`` runs plant, controller and trajectory in lockstep (or realtime)
on one of two engines that write the same bag: ``--engine dds`` (the default: separate node
processes on DDS, resolved as ``ros2 run`` does, loopback only, a domain of the run's own) or
``--engine inprocess`` (the same cores stepped in this process, no DDS; for speed and studies).
It writes the bag, ``run.yaml`` (what was run), ``metrics.json``/``.csv`` and the figures into
one run folder and prints where they are.

``stewart-sim sweep`` runs the scenarios for every feedforward model and compensation setting
(in-process by default) and writes the comparison table and figures.

Every run ends with a *verdict* (:mod:`stewart_sim.analysis.verdict`): saturation, watchdog trips,
rejected commands, legs beyond their stroke and, on the DDS engine, realtime deadline misses and
messages the recorder lost, against the scenario's bounds. Exit codes of ``run``: 0 = the run
finished and passed its verdict; 1 = the run could not complete (the message says why);
2 = bad command line; 3 = the run finished but its verdict failed (the summary says which
bound; ``verdict.json`` in the run folder).

``stewart-sim perturb`` draws an as-built platform file (:mod:`stewart_sim.study.perturb`),
``stewart-sim calibrate BAG`` identifies one from a bag (:mod:`stewart_sim.study.calibrate`),
``stewart-sim study SPEC`` runs a Monte Carlo robustness study (:mod:`stewart_sim.study.run`).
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
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Sequence

# Only light modules at the top: `stewart-sim --help` and a usage error must answer without
# loading rclpy, numba, dask or matplotlib (seconds on a loaded machine; #25 item 6,
# test/system/test_cli_imports.py). The engines, the analysis and the study load what they need
# when a command runs.
from stewart_sim.engines.procs import ros_environment, start_node
from stewart_sim.engines.run import format_timings, process_age_s, run_scenario
from stewart_sim.engines.scenario import (DEFAULT_STALL_ABORT_S, DEFAULT_TIMEOUT_S, ENGINES,
                                          RunError, ScenarioError, load_scenarios)

__all__ = ['main', 'build_parser', 'EXIT_OK', 'EXIT_RUN_FAILED', 'EXIT_BAD_COMMAND_LINE',
           'EXIT_INTERRUPTED']

#: Exit codes of ``run`` and ``sweep`` (README "Exit codes"; 3 is
#: :data:`stewart_sim.analysis.verdict.EXIT_VERDICT_FAILED`). A bad command line (unknown
#: scenario, a malformed or refused ``--set``, an existing ``--out`` bag) is 2, as argparse's
#: own errors.
EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_COMMAND_LINE = 2
#: Interrupted (Ctrl-C): 128 + SIGINT, as a shell reports it.
EXIT_INTERRUPTED = 130

# The config module, not .controller: that one loads the compiled step (numba).
from stewart_control.config import FEEDFORWARD_MODELS  # noqa: E402 - the one definition

#: The sweep's default ladder (the README's results table); ``enhanced_paper`` (the paper's
#: eqs 26-27 as printed, docs/MODEL.md) on request with ``--models``.
SWEEP_MODELS = tuple(m for m in FEEDFORWARD_MODELS if m != 'enhanced_paper')


def _cmd_run(args: argparse.Namespace) -> int:
    # What the interpreter and the imports took before the run (run.yaml's timings_s).
    timings = {'imports': round(process_age_s(), 3)}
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
                              analyse=not args.no_analysis, namespace=args.namespace,
                              timings_s=timings)
    except ScenarioError as err:
        print(f'stewart-sim run: {err}', file=sys.stderr)
        return EXIT_BAD_COMMAND_LINE
    except RunError as err:
        print(f'stewart-sim run: {err}', file=sys.stderr)
        return EXIT_RUN_FAILED
    except KeyboardInterrupt:
        # The engine's clean-up has run: every node stopped, the recorder last.
        bag = out / 'bag'
        closed = (f'the bag {bag} is closed' if (bag / 'metadata.yaml').is_file() else
                  'no bag was closed')
        print(f'stewart-sim run: interrupted (Ctrl-C); the nodes are stopped, {closed}',
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if args.profile:
        print('where the time went (wall; also timings_s in run.yaml):\n'
              + format_timings(result.timings_s))
    print(f'run folder: {result.folder.resolve()}')
    if result.verdict is not None and not result.verdict.passed:
        from stewart_sim.analysis.verdict import EXIT_VERDICT_FAILED

        failed = '; '.join(c.line().removeprefix('FAIL ') for c in result.verdict.failures)
        print(f'stewart-sim run: the run finished but failed its verdict: {failed}',
              file=sys.stderr)
        return EXIT_VERDICT_FAILED
    return EXIT_OK


class _SweepFailed(Exception):
    """A sweep stops: the message (printed after ``stewart-sim sweep: ``) says why."""

    def __init__(self, message: str, exit_code: int = EXIT_RUN_FAILED) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def _cmd_sweep(args: argparse.Namespace) -> int:
    from stewart_sim.analysis import results
    from stewart_sim.study.progress import progress_bar

    stamp = _dt.datetime.now().strftime('%Y%m%d-%H%M%S')
    root = Path(args.out) if args.out else Path('runs') / f'sweep-{stamp}'
    models = args.models.split(',')
    comps = args.compensations.split(',')
    try:
        _check_sweep_choices(models, comps)
        rows: list[dict[str, Any]] = []
        total = 0 if args.table_only else len(args.scenarios) * len(models) * len(comps)
        with progress_bar(total, 'sweep', enabled=not args.no_progress and total > 0) as bar:
            for scenario in args.scenarios:
                rows += _sweep_scenario(args, root, scenario, models, comps, bar)
        table = results.markdown_table(rows)
        (root / 'results.md').write_text(table + '\n')
        (root / 'results.json').write_text(json.dumps(rows, indent=2))
        print(table)
        print(f'sweep folder: {root.resolve()}')
        if args.update_docs:
            _sweep_to_docs(args, root, comps, table, rows)
    except _SweepFailed as err:
        print(f'stewart-sim sweep: {err}', file=sys.stderr)
        return err.exit_code
    return EXIT_OK


def _check_sweep_choices(models: Sequence[str], comps: Sequence[str]) -> None:
    for comp in comps:
        if comp not in ('off', 'on'):
            raise _SweepFailed(f"--compensations takes off and/or on, got '{comp}'",
                               EXIT_BAD_COMMAND_LINE)
    for model in models:
        if model not in FEEDFORWARD_MODELS:
            raise _SweepFailed(f"unknown model '{model}'; valid: {', '.join(FEEDFORWARD_MODELS)}",
                               EXIT_BAD_COMMAND_LINE)


def _sweep_scenario(args: argparse.Namespace, root: Path, scenario: str,
                    models: Sequence[str], comps: Sequence[str], bar: Any
                    ) -> list[dict[str, Any]]:
    """Run (unless ``--table-only``) one scenario for every model and setting; its rows."""
    from stewart_sim.analysis import results
    from stewart_sim.analysis.figures import compare_figure

    rows, bags, labels, compensated = [], [], [], []
    for model in models:
        for comp in comps:
            folder = root / scenario / f'{model}_comp-{comp}'
            if not args.table_only:
                _sweep_run(args, folder, scenario, model, comp, bar)
                bar.update(1)
            if not (folder / 'metrics.json').is_file():
                raise _SweepFailed(f'no {folder / "metrics.json"}')
            metrics = json.loads((folder / 'metrics.json').read_text())
            rows.append(results.summarise(metrics, {
                'scenario': scenario, 'feedforward_model': model, 'compensation': comp}))
            bags.append(folder / 'bag')
            labels.append(f'{model}, comp {comp}')
            compensated.append(comp == 'on')
    if not (args.table_only and (root / f'compare_{scenario}.png').is_file()):
        compare_figure(bags, labels, root / f'compare_{scenario}.png', compensated=compensated)
    return rows


def _sweep_run(args: argparse.Namespace, folder: Path, scenario: str, model: str,
               comp: str, bar: Any) -> None:
    # through the bar: the line goes above it instead of through it
    bar.write(f'[stewart-sim] sweep: {scenario}, feedforward {model}, compensation {comp}',
              file=sys.stdout)
    try:
        run = run_scenario(scenario, folder, engine=args.engine, feedforward_model=model,
                           compensation=comp == 'on', overrides=args.set,
                           record_rate_hz=args.record_rate_hz, timeout_s=args.timeout,
                           quiet=True)
    except RunError as err:
        code = EXIT_BAD_COMMAND_LINE if isinstance(err, ScenarioError) else EXIT_RUN_FAILED
        raise _SweepFailed(f'{scenario}/{model}/{comp}: {err}', code) from None
    if run.verdict is not None and not run.verdict.passed:
        print(f'stewart-sim sweep: {scenario}/{model}/{comp}: '
              + run.verdict.summary().splitlines()[0], file=sys.stderr)


def _sweep_to_docs(args: argparse.Namespace, root: Path, comps: Sequence[str], table: str,
                   rows: list[dict[str, Any]]) -> None:
    """Copy the figures and tables to ``--update-docs`` (and the README section, if asked)."""
    import shutil

    from stewart_sim.analysis import results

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
        section = _sweep_readme_section(args.scenarios, docs, Path(args.update_readme), table)
        if not results.update_readme(Path(args.update_readme), section):
            raise _SweepFailed(f'no results markers in {args.update_readme}')
        print(f'updated the Results section of {args.update_readme}')


def _sweep_readme_section(scenarios: Sequence[str], docs: Path, readme: Path, table: str) -> str:
    section = [table, '']
    rel = os.path.relpath(docs, readme.parent)
    for scenario in scenarios:
        section.append(f'**{scenario}** — paper Fig. {"3" if "heave" in scenario else "4"}'
                       ' a–d (enhanced feedforward, demanded dotted) and the comparison '
                       'across feedforward models:')
        section.append('')
        figs = [f'{scenario}_fig_{x}.png' for x in
                ('a_pose', 'b_velocity', 'c_leg_forces', 'd_currents')]
        section.append(' '.join(f'![{f}]({rel}/{f})' for f in figs if (docs / f).exists()))
        section.append(f'![compare {scenario}]({rel}/compare_{scenario}.png)')
        section.append('')
    return '\n'.join(section)


def _demo(args: argparse.Namespace) -> int:
    from stewart_sim.engines.dds import choose_domain

    # The domain rule of `run`: --domain-id, else the ROS_DOMAIN_ID you exported, else a free one.
    domain, _hold = choose_domain(args.domain_id)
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
    from stewart_sim import bags as bag_io

    try:
        if args.action == 'recover':
            try:
                report = bag_io.recover_bag(args.bag, keep_original=not args.discard_damaged)
            except bag_io.BagComplete as done:
                print(done)             # a sound bag (e.g. recovered before): nothing to do
                return 0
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


def _positive_s(text: str) -> float:
    """Parse a duration option: a finite number of seconds > 0 (argparse names the option)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected seconds > 0, got {text!r}') from None
    if not 0.0 < value < float('inf'):
        raise argparse.ArgumentTypeError(f'expected seconds > 0, got {text!r}')
    return value


def _domain_id(text: str) -> int:
    """Parse a ROS_DOMAIN_ID option: an integer in [0, 232]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer in [0, 232], got {text!r}'
                                         ) from None
    if not 0 <= value <= 232:
        raise argparse.ArgumentTypeError(f'expected an integer in [0, 232], got {text!r}')
    return value


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults shown, descriptions kept as written."""


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``stewart-sim`` (every ``--help`` shows defaults)."""
    parser = argparse.ArgumentParser(prog='stewart-sim', description=__doc__,
                                     formatter_class=_Formatter)
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    names = _scenario_names()
    _add_run_parser(sub, names)
    _add_sweep_parser(sub, names)
    # Sub-commands with a module of their own (each adds its parser and its dispatch).
    from stewart_sim.study import calibrate as calibrate_cli
    from stewart_sim.study import perturb as perturb_cli
    from stewart_sim.study import run as study
    for command in (perturb_cli, calibrate_cli, study):
        command.add_parser(sub, _Formatter)
    sub.add_parser('analyse', help='analyse a bag (`stewart-sim analyse --help` for options; '
                   'same as `ros2 run stewart_sim analyse`)', add_help=False)
    _add_bag_and_demo_parsers(sub)
    return parser


def _add_run_parser(sub: Any, names: str) -> None:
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
    run.add_argument('--timeout', type=_positive_s, default=DEFAULT_TIMEOUT_S,
                     help='wall-time limit of the run (s, > 0)')
    run.add_argument('--stall-abort', type=_positive_s, default=DEFAULT_STALL_ABORT_S,
                     help='lockstep: end the run with an error when a peer is late this long '
                     '(s, wall clock, > 0: 0 does not mean "never"; give a larger value to '
                     'wait longer)')
    run.add_argument('--domain-id', type=_domain_id, default=None,
                     help='ROS_DOMAIN_ID of the run (dds engine); default: the ROS_DOMAIN_ID '
                     'you exported, else a free one')
    run.add_argument('--namespace', default='/',
                     help='ROS namespace of every node of the run (dds engine), e.g. /platform_a: '
                     'its topics move there (/platform_a/legs/state), so runs share a domain; '
                     'the bag keeps the suite names (/legs/state)')
    run.add_argument('--no-analysis', action='store_true', help='skip metrics and figures')
    run.add_argument('--profile', action='store_true',
                     help='print the wall time of each phase (imports, start-up, stepping, bag '
                     'closing, analysis, figures, verdict; always in run.yaml as timings_s)')
    run.set_defaults(func=_cmd_run)


def _add_sweep_parser(sub: Any, names: str) -> None:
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
    sweep.add_argument('--timeout', type=_positive_s, default=DEFAULT_TIMEOUT_S,
                       help='wall-time limit of each run (s, > 0)')
    sweep.add_argument('--no-progress', action='store_true',
                       help='no progress bar (runs done, elapsed, ETA) on stderr')
    sweep.add_argument('--update-docs', metavar='DIR',
                       help='also copy the table and figures into DIR (e.g. docs/results)')
    sweep.add_argument('--table-only', action='store_true',
                       help='do not run: rebuild the table (and docs) from the runs in --out')
    sweep.add_argument('--update-readme', metavar='README',
                       help='with --update-docs: rewrite the Results section of README')
    sweep.set_defaults(func=_cmd_sweep)


def _add_bag_and_demo_parsers(sub: Any) -> None:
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
    demo.add_argument('--timeout', type=_positive_s, default=20.0,
                      help='seconds to wait (s, > 0)')
    demo.add_argument('--domain-id', type=_domain_id, default=None,
                      help='ROS_DOMAIN_ID of the demo; default: the ROS_DOMAIN_ID you '
                      'exported, else a free one (as `run`)')
    demo.set_defaults(func=_demo)


def _interrupt_once(signum: int, frame: Any) -> None:
    """SIGINT handler: the first Ctrl-C interrupts; the clean-up that follows is not."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.unraisablehook = _unraisable_after_interrupt
    raise KeyboardInterrupt


def _unraisable_after_interrupt(unraisable: Any) -> None:
    """``sys.unraisablehook`` once interrupted: one known echo of the interrupt is dropped.

    A KeyboardInterrupt raised while rclpy's executor was constructing a ``Task`` leaves it
    half built (``Future.__init__`` stopped before ``_exception`` was set); collecting it,
    ``Future.__del__`` fails with an AttributeError that Python prints as a traceback after
    the run's one line (a clean-clone test run saw it once). That object is garbage and the
    error says nothing; everything else goes to Python's own hook.
    """
    func = unraisable.object
    if (unraisable.exc_type is AttributeError
            and getattr(func, '__qualname__', '') == 'Future.__del__'
            and getattr(func, '__module__', '') == 'rclpy.task'):
        return
    sys.__unraisablehook__(unraisable)


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the chosen sub-command.

    Ctrl-C: the command's clean-up runs (a run stops its nodes, the recorder closes the bag),
    then one line and exit code :data:`EXIT_INTERRUPTED`, no traceback.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, _interrupt_once) if main_thread else None
    try:
        if argv and argv[0] == 'analyse':
            from stewart_sim.analysis import report

            return int(report.main(argv[1:]))   # its own parser, its own --help
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except KeyboardInterrupt:
        command = f'stewart-sim {argv[0]}' if argv else 'stewart-sim'
        print(f'{command}: interrupted (Ctrl-C); stopped what it had started', file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)


def entry() -> int:
    """Console script ``stewart-sim`` and ``python -m stewart_sim.cli.main``: :func:`main`.

    If this process's DDS teardown hung (``engines.dds.TEARDOWN_HUNG``: the run itself ended,
    its bag closed), the process ends here with the command's code rather than in DDS
    destructors at interpreter exit, which could hang the same way.
    """
    code = main()
    dds = sys.modules.get('stewart_sim.engines.dds')
    if dds is not None and dds.TEARDOWN_HUNG.is_set():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == '__main__':
    sys.exit(entry())
