"""A run, described once: the one input both engines take.

The scenario, the parameters of every node, the end time, what is recorded: both engines take
this one description, so they cannot be configured differently.

``config/scenarios.yaml`` names the scenarios (per-node parameter sections, a description and
a ``settle_s``); :func:`build_run_spec` applies the run's options (feedforward model,
compensation, plant and controller parameter files, ``--set NODE.PARAM=VALUE`` overrides),
adds the lockstep wiring (end time, start gates, recorder window), and validates every node
parameter against the node's own table, so a bad value is refused before anything starts.

End of a run: ``end_time_s = profile duration + settle_s`` (the profile's duration already
holds ``start_delay_s`` and ``final_hold_s``), rounded to a whole step; every node knows it, so
the last step — and, in lockstep, every recorded message — is the same in every run. Realtime
runs end at the same simulated time, with start gates too (the profile starts once plant,
controller and recorder are connected and the commands reach the plant).

Verdict: a scenario's ``verdict`` mapping (keys of :data:`DEFAULT_VERDICT`, documented in
docs/RELIABILITY.md) bounds what a run may show — saturated control steps, watchdog trips,
rejected commands, legs beyond their stroke, realtime deadline misses, messages the recorder
lost; ``stewart-sim run`` exits non-zero with a summary when a bound is exceeded
(:mod:`stewart_sim.analysis.verdict`). ``--set verdict.KEY=VALUE`` overrides one.

Provenance (the bag's ``custom_data``) names the platform files portably
(:func:`portable_path`): ``package://stewart_model/config/platform.yaml`` for an installed
file, a path relative to the working directory below it; never the machine's install prefix,
so a committed bag carries no developer's path. Their sha256 says which content it was.
"""
from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from stewart_model import build_platform, default_params_path, load_params
from stewart_model.errors import ParameterError, StewartError
# The names only, not stewart_ros.topics or .params: those import rclpy, and the CLI imports
# this module for its defaults (`stewart-sim --help` answers without loading rclpy). What
# needs rclpy is imported where it is used, when a run is built.
from stewart_ros.names import (LOCKSTEP_CLOCK_EVERY_STEPS, LOOKAHEAD_STEPS,
                               RECORDER_ACK_EVERY_STEPS, RECORDER_WINDOW_STEPS, TOPIC_CLOCK,
                               TOPIC_CURRENTS, TOPIC_DEMAND, TOPIC_LEG_STATE,
                               TOPIC_TRACKER_POSE)

__all__ = ['ENGINES', 'TIMING_MODES', 'NODES', 'RunSpec', 'RunError', 'ScenarioError',
           'DEFAULT_TIMEOUT_S', 'DEFAULT_STALL_ABORT_S', 'DEFAULT_VERDICT', 'load_scenarios',
           'build_run_spec', 'apply_overrides', 'parse_override', 'machine_fingerprint',
           'verdict_limits', 'portable_path', 'resolve_portable_path', 'PACKAGE_URI',
           'place_on_cpus']

ENGINES = ('dds', 'inprocess')
TIMING_MODES = ('lockstep', 'realtime')
#: (package, executable, section) of the simulation's nodes.
NODES = (('stewart_sim', 'plant', 'plant'), ('stewart_control', 'controller', 'controller'),
         ('stewart_sim', 'trajectory', 'trajectory'))
SECTIONS = ('plant', 'controller', 'trajectory', 'recorder')
DEFAULT_SETTLE_S = 0.5
#: Wall-clock limit of one run (s): a bound against hangs, far above any scenario's need.
DEFAULT_TIMEOUT_S = 1800.0
#: A lockstep stall longer than this (wall clock, s) ends the run with an error.
DEFAULT_STALL_ABORT_S = 120.0
#: What a run may show and still pass (a scenario's ``verdict`` overrides keys): counts are
#: over the whole run, lengths in metres beyond the stroke ends.
DEFAULT_VERDICT: dict[str, float] = {
    'max_saturated_steps': 0,          # control steps with at least one leg at the limit
    'max_watchdog_trips': 0,           # plant safe-state entries
    'max_rejected_commands': 0,        # commands the plant refused
    'max_stroke_excess_m': 0.0,        # largest true length beyond a stroke end (m)
    'max_deadline_miss_fraction': 0.01,  # realtime: steps started > 1 period late / steps
    'min_fresh_command_fraction': 0.99,  # realtime: steps with a command new since the last
    'max_tracking_factor': 13.0,       # realtime: RMS error / lockstep (heave: 0.05 mm)
    'lockstep_tracking_rms_m': 0.0,    # the scenario's lockstep RMS error, worst x/y/z (m)
    'lockstep_tracking_rms_rad': 0.0,  # ... worst roll/pitch/yaw (rad); 0 = no bound
    'max_dropped_messages': 0,         # published on a recorded topic, not in the bag
}


class RunError(StewartError):
    """A run could not complete; the message says which node and why."""


class ScenarioError(RunError):
    """A scenario or a run option is invalid; the message says which and why."""


@dataclass
class RunSpec:
    """Everything a run is made of (both engines take this and nothing else).

    Attributes
    ----------
    scenario : str
        Scenario name.
    description : str
        Its one-line description.
    timing_mode : str
        ``lockstep`` or ``realtime`` (realtime only on the DDS engine).
    engine : str
        ``dds`` or ``inprocess``.
    sections : dict
        Parameters of each node (``plant``, ``controller``, ``trajectory``, ``recorder``),
        ROS parameter names and values, validated.
    end_time_s : float
        Simulated time of the last step (s), both timing modes.
    step_rate_hz : float
        The plant's step rate (Hz).
    recorded_topics : tuple of str
        What the bag holds.
    custom_data : dict
        The bag's ``custom_data`` (provenance).
    verdict : dict
        Bounds the run must keep (:data:`DEFAULT_VERDICT` keys).
    """

    scenario: str
    description: str
    timing_mode: str
    engine: str
    sections: dict[str, dict[str, Any]]
    end_time_s: float
    step_rate_hz: float
    recorded_topics: tuple[str, ...]
    custom_data: dict[str, str] = field(default_factory=dict)
    verdict: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_VERDICT))

    def to_dict(self) -> dict[str, Any]:
        """Plain data for run.yaml."""
        return {'scenario': self.scenario, 'description': self.description,
                'timing_mode': self.timing_mode, 'engine': self.engine,
                'end_time_s': self.end_time_s, 'step_rate_hz': self.step_rate_hz,
                'recorded_topics': list(self.recorded_topics),
                'verdict': dict(self.verdict),
                'parameters': copy.deepcopy(self.sections)}


def machine_fingerprint() -> str:
    """CPU model and the numerics' versions: what may change a result's last bits.

    Stored in every bag (``stewart/machine``): two lockstep runs on machines with the same
    fingerprint give identical bags; elsewhere libm/BLAS may round differently.
    """
    import platform

    import numpy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    # The installed version, not ``numba.__version__``: importing numba (and scipy with it)
    # took a second of every run's parameter check, before any node process was started.
    from importlib.metadata import PackageNotFoundError, version

    try:
        jit = f"numba {version('numba')}"
    except PackageNotFoundError:
        jit = 'no numba'
    return f'{cpu}; numpy {numpy.__version__}; {jit}'


def _sha256(path: str) -> str:
    """Content hash of a parameter file: what the run used, wherever the file lives."""
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _share(package: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package))


#: Prefix of a file of an installed package in provenance (the ROS resource URI scheme).
PACKAGE_URI = 'package://'
#: Packages whose installed files provenance names by :data:`PACKAGE_URI`.
_PROVENANCE_PACKAGES = ('stewart_model', 'stewart_sim', 'stewart_control')


def portable_path(path: str | Path) -> str:
    """Return how provenance names the file ``path``: without the machine's prefix if it can.

    A file in an installed package's share directory becomes ``package://PKG/RELATIVE`` (as
    URDFs and resource_retriever write it), a file below the working directory its relative
    path; any other file keeps its absolute path. :func:`resolve_portable_path` inverts it.
    """
    from ament_index_python.packages import PackageNotFoundError

    resolved = Path(path).resolve()
    for package in _PROVENANCE_PACKAGES:
        try:
            share = _share(package).resolve()
        except PackageNotFoundError:
            continue
        if resolved.is_relative_to(share):
            return f'{PACKAGE_URI}{package}/{resolved.relative_to(share).as_posix()}'
    cwd = Path.cwd().resolve()
    return resolved.relative_to(cwd).as_posix() if resolved.is_relative_to(cwd) \
        else str(resolved)


def resolve_portable_path(text: str) -> Path:
    """Return the file a provenance entry of :func:`portable_path` names, on this machine."""
    if text.startswith(PACKAGE_URI):
        package, _, relative = text[len(PACKAGE_URI):].partition('/')
        return _share(package) / relative
    return Path(text)


def load_scenarios(path: Path | None = None) -> dict[str, dict[str, Any]]:
    """Read the scenario table (default: the installed ``config/scenarios.yaml``)."""
    path = path or _share('stewart_sim') / 'config' / 'scenarios.yaml'
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as err:
        raise ScenarioError(f'{path}: cannot read the scenarios ({err})') from None
    if not isinstance(data, dict) or not data:
        raise ScenarioError(f'{path}: no scenarios defined')
    return data


def verdict_limits(given: Mapping[str, Any] | None, where: str = 'verdict') -> dict[str, float]:
    """Return the verdict bounds: :data:`DEFAULT_VERDICT` with ``given`` applied, checked.

    Raises
    ------
    ScenarioError
        An unknown key (with the valid ones) or a value that is not a number >= 0.
    """
    out = dict(DEFAULT_VERDICT)
    for key, value in (given or {}).items():
        if key not in DEFAULT_VERDICT:
            raise ScenarioError(f'{where}: unknown key {key!r}; valid: '
                                f'{", ".join(DEFAULT_VERDICT)}')
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value < 0:
            raise ScenarioError(f'{where}.{key}: {value!r} is not a number >= 0')
        integral = isinstance(DEFAULT_VERDICT[key], int) and float(value).is_integer()
        out[key] = int(value) if integral else float(value)
    return out


_EXPONENT_FLOAT = re.compile(r'[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+')


def parse_override(item: str, sections: Sequence[str] = SECTIONS) -> tuple[str, str, Any]:
    """``NODE.PARAM=VALUE`` -> (node, param, value); the value is read as YAML.

    Raises
    ------
    ScenarioError
        Malformed item or value, or an unknown node.
    """
    key, sep, raw = item.partition('=')
    node, dot, name = key.partition('.')
    if not sep or not dot or not name or node not in sections:
        raise ScenarioError(f'--set {item!r}: expected NODE.PARAM=VALUE with NODE one of '
                            f'{", ".join(sections)}')
    try:
        value = yaml.safe_load(raw) if raw.strip() else ''
    except yaml.YAMLError as err:
        first = str(err).splitlines()[0]
        raise ScenarioError(f'--set {item!r}: {raw!r} is not a valid value ({first})') from None
    if isinstance(value, str) and _EXPONENT_FLOAT.fullmatch(raw.strip()):
        value = float(raw)      # YAML 1.1 reads 5e-5 (no dot) as a string; a number is meant
    return node, name, value


def apply_overrides(sections: dict[str, dict[str, Any]], overrides: Sequence[str]) -> None:
    """Apply ``--set`` items to the parameter sections.

    ``verdict.KEY`` items go to the verdict section, when ``sections`` has one.
    """
    names = tuple(sections)
    for item in overrides:
        node, name, value = parse_override(item, names)
        sections[node][name] = value


def _validate(sections: dict[str, dict[str, Any]]) -> None:
    """Validate every section against its node's parameter table (no node is started)."""
    from stewart_control.controller_node import resolve_controller
    from stewart_ros.params import resolve_parameters
    from stewart_sim.plant.node import PARAMETERS as PLANT
    from stewart_sim.bags.recorder_node import PARAMETERS as RECORDER
    from stewart_sim.trajectory.node import PARAMETERS as TRAJECTORY

    try:
        sections['plant'] = _typed(resolve_parameters(PLANT, sections['plant'], node='plant'),
                                   sections['plant'])
        sections['trajectory'] = _typed(resolve_parameters(
            TRAJECTORY, sections['trajectory'], node='trajectory'), sections['trajectory'])
        resolve_controller(sections['controller'])
        rec = {k: v for k, v in sections['recorder'].items() if k != 'output'}
        resolve_parameters(RECORDER, rec, node='recorder')
    except ParameterError as err:
        raise ScenarioError(str(err)) from None


def _typed(values: Mapping[str, Any], given: Mapping[str, Any]) -> dict[str, Any]:
    """Return the given parameters with their coerced values (e.g. 2 -> 2.0 for a double)."""
    return {k: (values[k] if k in values else v) for k, v in given.items()}


def _profile(trajectory: Mapping[str, Any]) -> Any:
    """Return the checked profile the trajectory node would stream."""
    from stewart_ros.params import resolve_parameters
    from stewart_sim.trajectory.node import PARAMETERS, make_trajectory_io, trajectory_config

    cfg = trajectory_config(resolve_parameters(PARAMETERS, trajectory, node='trajectory'))
    try:
        io = make_trajectory_io(cfg, lambda level, text: None)
    except ParameterError as err:   # a bad motion record or spec: one line, nothing started
        raise ScenarioError(str(err)) from None
    if io.profile is None:
        raise ScenarioError(f'trajectory refused the profile: {io.message}')
    return io.profile


def _profile_duration_s(trajectory: Mapping[str, Any]) -> float:
    return float(_profile(trajectory).duration_s)


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return 0.0      # not a number: the parameter validation names it


def _node_sections(spec: Mapping[str, Any], mode: str) -> dict[str, dict[str, Any]]:
    """Return the scenario's node sections (and ``verdict``), with the timing mode set."""
    sections = {name: dict(spec.get(name) or {}) for name in SECTIONS}
    sections['verdict'] = dict(spec.get('verdict') or {})
    for name in ('plant', 'controller', 'trajectory'):
        sections[name].setdefault('timing_mode', mode)
    if mode == 'realtime':
        # Realtime: the trajectory's ticks and the recorder's receive times run on /clock.
        # Lockstep needs no node clock (stamps come with the messages), and every node with
        # use_sim_time adds a /clock subscription: a callback per step (70 us of CPU a step
        # here). Nor does the realtime controller read its node clock (its time is the
        # LegState's stamp, its watchdogs the steady clock), so it goes without.
        for name in ('trajectory', 'recorder'):
            sections[name].setdefault('use_sim_time', True)
    return sections


def _apply_run_options(sections: dict[str, dict[str, Any]], feedforward_model: str | None,
                       compensation: bool | None, plant_params: str | None,
                       controller_params: str | None) -> None:
    """Put the command line's model, compensation and platform files into the sections."""
    if feedforward_model is not None:
        sections['controller']['feedforward_model'] = feedforward_model
    if compensation is not None:
        sections['controller']['coupling_compensation'] = bool(compensation)
    if plant_params:
        sections['plant']['params_file'] = str(Path(plant_params).resolve())
    if controller_params:
        sections['controller']['params_file'] = str(Path(controller_params).resolve())


def _recorder_section(sections: dict[str, dict[str, Any]], record_topics: Sequence[str] | None,
                      record_rate_hz: float) -> dict[str, Any]:
    """Complete the recorder's section (topics, rate, log time) and the plant's equilibrium."""
    from stewart_ros.topics import DEFAULT_RECORDED_TOPICS

    rec = sections['recorder']
    if record_topics is not None:
        rec['topics'] = list(record_topics)
    rec.setdefault('topics', list(DEFAULT_RECORDED_TOPICS))
    plant = sections['plant']
    if (record_topics is None and _number(plant.get('tracker_rate_hz', 0.0)) > 0.0
            and TOPIC_TRACKER_POSE not in rec['topics']):
        rec['topics'] = [*rec['topics'], TOPIC_TRACKER_POSE]   # a tracker on is recorded
    if plant.get('initial_state') == 'equilibrium':
        # Equilibrium under the controller's servo: the plant needs the controller's platform.
        plant.setdefault('equilibrium_params_file', sections['controller'].get('params_file')
                         or str(default_params_path()))
    if record_rate_hz > 0:
        rec['max_rate_hz'] = float(record_rate_hz)
    rec.setdefault('log_time', 'header')  # bag log times = sim stamps: reproducible bags
    return rec


def _set_start_and_end(sections: dict[str, dict[str, Any]], settle_s: float,
                       rate_hz: float) -> float:
    """Set the plant's equilibrium start pose and every node's end time; return the end (s).

    The run ends on the first step at or after the profile's end plus ``settle_s``.
    """
    if sections['plant'].get('initial_state') == 'equilibrium':
        # The demand the plant starts in equilibrium under: the profile's first (default).
        sections['plant'].setdefault('initial_pose', [float(x) for x in _profile(
            sections['trajectory']).pose_derivatives(0.0)[0]])
    duration = _profile_duration_s(sections['trajectory'])
    end_time_s = math.ceil(round((duration + settle_s) * rate_hz, 6)) / rate_hz
    for name in ('plant', 'controller', 'trajectory'):
        sections[name]['end_time_s'] = end_time_s
    return end_time_s


def _custom_data(scenario: str, mode: str, engine: str, plant_file: str, ctrl_file: str,
                 end_time_s: float, controller: Mapping[str, Any]) -> dict[str, str]:
    """Return the bag's ``custom_data``: what was run, on which files, until when, where."""
    return {
        'stewart/scenario': scenario, 'stewart/timing_mode': mode, 'stewart/engine': engine,
        'stewart/neutral_height_m': repr(float(
            build_platform(load_params(plant_file)).neutral_height_m)),
        'stewart/plant_params': portable_path(plant_file),
        'stewart/controller_params': portable_path(ctrl_file),
        'stewart/plant_params_sha256': _sha256(plant_file),
        'stewart/controller_params_sha256': _sha256(ctrl_file),
        'stewart/end_time_s': repr(end_time_s),
        'stewart/machine': machine_fingerprint(),
        'stewart/feedforward_model': str(controller.get('feedforward_model', 'enhanced')),
        'stewart/coupling_compensation': str(bool(controller.get(
            'coupling_compensation', False))).lower(),
    }


def _wire_feed(sections: dict[str, dict[str, Any]], recorded: tuple[str, ...]) -> frozenset[str]:
    """Lockstep: the producers hand the recorder their recorded topics in blocks; return those.

    Each suite topic the recorder records and the plant, the controller or the trajectory
    publishes goes by the feed (:mod:`stewart_ros.blocks`): one delivery to the recorder every
    few dozen steps instead of three or more a step. A user's ``recorder.fed_topics`` stands
    (``[]``: every topic subscribed, as before); each must be such a topic.
    """
    from stewart_ros.topics import SUITE_TOPICS

    producers = ('plant', 'controller', 'trajectory')
    rec = sections['recorder']
    feedable = [t for t in recorded if t in SUITE_TOPICS and SUITE_TOPICS[t].publisher in
                producers]
    fed = list(rec.get('fed_topics') or []) if 'fed_topics' in rec else feedable
    wrong = [t for t in fed if t not in feedable]
    if wrong:
        raise ScenarioError(f'recorder.fed_topics: {", ".join(map(str, wrong))} not a '
                            'recorded topic of the plant, controller or trajectory '
                            f'({", ".join(feedable)})')
    rec['fed_topics'] = fed
    for node in producers:
        sections[node]['record_feed_topics'] = [t for t in fed
                                                if SUITE_TOPICS[t].publisher == node]
    return frozenset(fed)


def _wire_demand_blocks(sections: dict[str, dict[str, Any]]) -> bool:
    """Lockstep: the trajectory's demands reach the controller a tick's block at a time.

    Both sides must agree (one publishes the blocks, the other takes its demands there only):
    a user's setting on one side is given to the other; differing settings are refused.
    """
    traj, ctrl = sections['trajectory'], sections['controller']
    chosen = [s['demand_blocks'] for s in (traj, ctrl) if 'demand_blocks' in s]
    if len(chosen) == 2 and bool(chosen[0]) != bool(chosen[1]):
        raise ScenarioError(f'trajectory.demand_blocks={chosen[0]} but controller.demand_blocks='
                            f'{chosen[1]}: the controller would wait for demands the trajectory '
                            'does not send; set both, or one (the other follows)')
    on = bool(chosen[0]) if chosen else True
    traj['demand_blocks'] = ctrl['demand_blocks'] = on
    return on


def _wire_start_gates(sections: dict[str, dict[str, Any]], recorded: tuple[str, ...],
                      fed: frozenset[str] = frozenset(), demand_blocks: bool = False) -> None:
    """Set each node's ``wait_for_subscribers``: the start gates, in both modes.

    A topic's first message goes out only once its readers (the peer, and the recorder when
    it records the topic) have matched; nothing is lost at t = 0. Readers are named, so a
    tool that subscribes as well cannot open a gate early. A ``fed`` topic reaches the
    recorder by a producer's ``/recorder/feed``, whose reader that producer's gate names; with
    ``demand_blocks`` the controller reads ``/platform/demand_blocks``, not the demands.
    """
    from stewart_ros.topics import SUITE_TOPICS, TOPIC_DEMAND_BLOCKS, TOPIC_RECORDER_FEED

    def gate(topic: str, *peers: str) -> str:
        names = [*peers, *(('recorder',) if topic in recorded and topic not in fed else ())]
        return f'{topic}={"+".join(names)}' if names else f'{topic}=0'

    def monitors(publisher: str, own: tuple[str, ...]) -> list[str]:
        mine = [t for t in recorded if SUITE_TOPICS.get(t) is not None
                and SUITE_TOPICS[t].publisher == publisher]
        feed = [f'{TOPIC_RECORDER_FEED}=recorder'] if set(mine) & fed else []
        return [gate(t) for t in mine if t not in own and t not in fed] + feed
    sections['plant']['wait_for_subscribers'] = [
        gate(TOPIC_LEG_STATE, 'controller'), gate(TOPIC_CLOCK, 'trajectory')] + monitors(
        'plant', (TOPIC_LEG_STATE, TOPIC_CLOCK))
    sections['controller']['wait_for_subscribers'] = [gate(TOPIC_CURRENTS, 'plant')] + monitors(
        'controller', (TOPIC_CURRENTS,))
    demand = ([gate(TOPIC_DEMAND), f'{TOPIC_DEMAND_BLOCKS}=controller'] if demand_blocks
              else [gate(TOPIC_DEMAND, 'controller')])
    sections['trajectory']['wait_for_subscribers'] = demand + monitors('trajectory',
                                                                       (TOPIC_DEMAND,))


def _set_recorder_window(plant: dict[str, Any], recorded: tuple[str, ...]) -> None:
    """Lockstep: hold the plant within a window of the recorder's acknowledgements.

    The recorder acknowledges only the streams it records (``acknowledged_streams``); when it
    records none (statuses only, say) there is nothing to wait for, and a window would hold
    the plant at its first step until the stall abort. A user's ``plant.recorder_window_steps``
    stands, unless it asks for a window no acknowledgement can open.
    """
    from stewart_ros.topics import acknowledged_streams

    streams = acknowledged_streams(recorded)
    window = plant.setdefault('recorder_window_steps',
                              RECORDER_WINDOW_STEPS if streams else 0)
    if _number(window) > 0 and not streams:
        raise ScenarioError(
            f'plant.recorder_window_steps={window}: the recorder records no per-step or '
            f'monitor stream ({", ".join(recorded) or "nothing"}), so it never acknowledges '
            'and the plant would wait at its first step; record one, or set it to 0')


def _set_clock_rate(sections: dict[str, dict[str, Any]], rate_hz: float) -> None:
    """Lockstep: the plant's ``/clock`` every few steps, as many as the trajectory looks ahead.

    The trajectory publishes the demands up to ``lookahead_steps`` past each tick, so a tick
    every ``lookahead_steps + 1`` steps keeps the controller's demand there before the
    plant's LegState; a user's ``plant.clock_rate_hz`` stands unless it would leave steps
    without a demand (the loop would stall).
    """
    lookahead = int(_number(sections['trajectory'].get('lookahead_steps', LOOKAHEAD_STEPS)))
    plant = sections['plant']
    if 'clock_rate_hz' not in plant:
        plant['clock_rate_hz'] = rate_hz / max(1, min(LOCKSTEP_CLOCK_EVERY_STEPS, lookahead + 1))
        return
    clock_hz = _number(plant['clock_rate_hz'])
    every = 1 if clock_hz <= 0.0 else max(1, int(round(rate_hz / clock_hz)))
    if every > lookahead + 1:
        raise ScenarioError(
            f'plant.clock_rate_hz={plant["clock_rate_hz"]}: /clock every {every} steps, but the '
            f'trajectory publishes its demands only lookahead_steps={lookahead} ahead of a '
            f'tick, so the controller would wait for a demand not yet published; set '
            f'trajectory.lookahead_steps >= {every - 1} or a higher clock rate')


def _wire_lockstep(sections: dict[str, dict[str, Any]], recorded: tuple[str, ...],
                   rate_hz: float) -> None:
    """Lockstep: the start gates, the recorder's feed and window, the demand blocks, /clock."""
    _wire_start_gates(sections, recorded, _wire_feed(sections, recorded),
                      _wire_demand_blocks(sections))
    _set_recorder_window(sections['plant'], recorded)
    _set_clock_rate(sections, rate_hz)
    sections['recorder']['lockstep_ack_period_s'] = RECORDER_ACK_EVERY_STEPS / rate_hz


def place_on_cpus(sections: dict[str, dict[str, Any]],
                   cpus: Sequence[int] | None = None) -> None:
    """Lockstep over DDS: the plant and the controller on one CPU, the others on the rest.

    Their steps alternate, so one CPU serves both, and a hand-over on one CPU wakes no other
    (:mod:`stewart_ros.cpus`: measured 1.5-2x the steps per second quiet, 2.5-3.5x under two
    CPU hogs). The loop takes the last CPU this process may use (``cpus``; the first usually
    serves more interrupts), the trajectory and the recorder the others. A user's
    ``cpu_affinity`` of a node stands (``[]``: that node on any CPU); on one CPU nothing is
    pinned.
    """
    if cpus is None:
        from stewart_ros.cpus import allowed_cpus

        cpus = allowed_cpus()
    if len(cpus) < 2:
        return
    loop, rest = [int(cpus[-1])], [int(c) for c in cpus[:-1]]
    for node in ('plant', 'controller'):
        sections[node].setdefault('cpu_affinity', loop)
    for node in ('trajectory', 'recorder'):
        sections[node].setdefault('cpu_affinity', rest)


def _wire_realtime(sections: dict[str, dict[str, Any]], recorded: tuple[str, ...]) -> None:
    """Realtime: the start gates, the loop's SCHED_FIFO priorities, the profile's start."""
    if sections['recorder'].get('fed_topics'):
        raise ScenarioError('recorder.fed_topics: the recorder is fed in blocks in lockstep '
                            'runs only; a realtime recorder subscribes to every topic')
    _wire_start_gates(sections, recorded)
    # SCHED_FIFO as ros2_control's loop: the plant's stepping 50 (its receive path 49), the
    # controller's receive -> step -> publish 49, the trajectory's 48.
    sections['plant'].setdefault('realtime_priority', 50)
    sections['controller'].setdefault('realtime_priority', 49)
    sections['trajectory'].setdefault('realtime_priority', 48)
    # The profile starts once the controller's commands reach the plant.
    sections['trajectory'].setdefault('wait_for_plant_running', True)


def build_run_spec(scenario: str, *, engine: str = 'dds', realtime: bool = False,
                   feedforward_model: str | None = None, compensation: bool | None = None,
                   plant_params: str | None = None, controller_params: str | None = None,
                   overrides: Sequence[str] = (), record_rate_hz: float = 0.0,
                   record_topics: Sequence[str] | None = None,
                   scenarios: Mapping[str, Any] | None = None) -> RunSpec:
    """Resolve a scenario and the run's options into a :class:`RunSpec`.

    Raises
    ------
    ScenarioError
        Unknown scenario or engine, invalid parameter (named), refused profile.
    """
    table = dict(scenarios) if scenarios is not None else load_scenarios()
    if scenario not in table:
        raise ScenarioError(f"unknown scenario '{scenario}'; valid: {', '.join(table)}")
    if engine not in ENGINES:
        raise ScenarioError(f"unknown engine '{engine}'; valid: {', '.join(ENGINES)}")
    mode = 'realtime' if realtime else 'lockstep'
    if realtime and engine == 'inprocess':
        raise ScenarioError('the in-process engine steps in lockstep only; --realtime needs '
                            '--engine dds')
    spec = table[scenario] or {}
    if not isinstance(spec, dict):
        raise ScenarioError(f"scenario '{scenario}': expected a mapping of node sections, got "
                            f'{type(spec).__name__}')
    sections = _node_sections(spec, mode)
    _apply_run_options(sections, feedforward_model, compensation, plant_params,
                       controller_params)
    apply_overrides(sections, overrides)
    verdict = verdict_limits(sections.pop('verdict'), f"scenario '{scenario}' verdict")
    rec = _recorder_section(sections, record_topics, record_rate_hz)
    _validate(sections)

    plant_file = sections['plant'].get('params_file') or str(default_params_path())
    ctrl_file = sections['controller'].get('params_file') or str(default_params_path())
    rate = float(sections['plant'].get('rate_hz', 1000.0))
    sections['trajectory'].setdefault('step_rate_hz', rate)
    sections['controller'].setdefault('control_rate_hz', rate)
    recorded = tuple(rec['topics'])
    end_time_s = _set_start_and_end(sections, float(spec.get('settle_s', DEFAULT_SETTLE_S)),
                                    rate)
    if mode == 'lockstep':
        _wire_lockstep(sections, recorded, rate)
        if engine == 'dds':
            place_on_cpus(sections)
    else:
        _wire_realtime(sections, recorded)
    custom = _custom_data(scenario, mode, engine, plant_file, ctrl_file, end_time_s,
                          sections['controller'])
    rec['custom_data'] = [f'{k}={v}' for k, v in custom.items()]
    return RunSpec(scenario, str(spec.get('description', '')), mode, engine, sections,
                   end_time_s, rate, recorded, custom, verdict)
