"""The verdict of a run: did it do what was asked, within the bounds its scenario allows.

A run that finishes is not yet a good run: a realtime run can miss its deadlines, a watchdog can
trip, currents can saturate, a leg can leave its stroke. :func:`judge` checks a finished run
against the scenario's bounds (:data:`stewart_sim.engines.scenario.DEFAULT_VERDICT`, overridden
by the scenario's ``verdict`` mapping or ``--set verdict.KEY=VALUE``) and says, for each bound,
what was seen. ``stewart-sim run`` prints the summary, writes ``verdict.json`` and exits with
:data:`EXIT_VERDICT_FAILED` when a bound is exceeded.

What is checked, and where it comes from:

* from the bag (both engines, both timing modes; the same bag gives the same verdict):
  ``max_saturated_steps`` (``/legs/currents`` steps with a saturated leg),
  ``max_watchdog_trips`` and ``max_rejected_commands`` (the largest counts in
  ``/plant/status``), ``max_stroke_excess_m`` (``/legs/state``: the measured lengths minus the
  plant's encoder offsets, against the plant's stroke ends);
* from the run's wall-clock facts (DDS engine, the nodes' final ``/lockstep/report``):
  ``max_deadline_miss_fraction`` (realtime: plant steps started more than one period late,
  per step), ``min_fresh_command_fraction`` (realtime: plant steps that applied a command new
  since the step before -- the controller answered in time --, per step; a lower bound) and
  ``max_dropped_messages`` (messages published on a recorded topic that the recorder did not
  receive);
* realtime, the tracking (from the bag, :func:`stewart_sim.analysis.metrics.compute_metrics`):
  the RMS error of the worst translation (m) and rotation (rad) DOF against the scenario's
  lockstep result (``lockstep_tracking_rms_m`` / ``_rad``, measured once per scenario; 0 = no
  bound) times ``max_tracking_factor`` -- a machine that keeps the plant's 1 kHz but starves
  the controller fails here, not only on deadlines.
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

__all__ = ['Check', 'Verdict', 'judge', 'bag_facts', 'tracking_facts', 'EXIT_VERDICT_FAILED']

#: Exit code of ``stewart-sim run`` when the run finished but its verdict failed.
EXIT_VERDICT_FAILED = 3


@dataclass(frozen=True)
class Check:
    """One bound: what was seen against what is allowed."""

    name: str
    value: float
    limit: float
    unit: str
    detail: str = ''
    #: ``max``: the value may be at most the limit; ``min``: at least the limit.
    bound: str = 'max'

    @property
    def passed(self) -> bool:
        """Within the bound."""
        return self.value >= self.limit if self.bound == 'min' else self.value <= self.limit

    def line(self) -> str:
        """One line for the summary."""
        unit = f' {self.unit}' if self.unit else ''
        mark = 'ok  ' if self.passed else 'FAIL'
        allowed = 'required >=' if self.bound == 'min' else 'allowed'
        text = (f'{mark} {self.name}: {_fmt(self.value)}{unit} ({allowed} '
                f'{_fmt(self.limit)}{unit})')
        return text + (f' — {self.detail}' if self.detail else '')

    def failure(self) -> str:
        """Return the bound broken, in a few words (``name value > limit``)."""
        return f"{self.name} {_fmt(self.value)} {'<' if self.bound == 'min' else '>'} " \
            f'{_fmt(self.limit)}'



def _fmt(x: float) -> str:
    return f'{x:d}' if isinstance(x, int) else f'{x:.4g}'


@dataclass
class Verdict:
    """Every check of a run; :attr:`passed` when all hold."""

    checks: list[Check] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Every bound held."""
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        """The bounds that did not hold."""
        return [c for c in self.checks if not c.passed]

    def summary(self) -> str:
        """Return a headline and one line per check."""
        head = ('verdict: PASSED' if self.passed else
                'verdict: FAILED (' + '; '.join(c.failure() for c in self.failures) + ')')
        return '\n'.join([head] + ['  ' + c.line() for c in self.checks])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {'passed': self.passed,
                'checks': [{**asdict(c), 'passed': c.passed} for c in self.checks]}

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write ``verdict.json``."""
        out = Path(path)
        out.write_text(json.dumps(self.to_dict(), indent=2) + '\n', encoding='utf-8')
        return out


Stroke = tuple[float, int, float]     # worst excess (m), its leg (1-6, 0 = none), time (s)


def _stroke_excess_per_message(raw: list[Any], offsets: Any, lo: float, hi: float
                               ) -> Stroke:
    """Return the largest stroke excess of LegState messages, decoded one by one (any layout).

    The first message with the largest excess wins; a message whose worst leg is NaN is passed
    over (its comparison is false).
    """
    from stewart_ros import wire
    from stewart_ros.topics import TOPIC_LEG_STATE

    worst, worst_leg, worst_t = 0.0, 0, 0.0
    for data in raw:
        try:
            legs = wire.decode_leg_state(bytes(data))
        except wire.WireError as err:
            raise wire.WireError(f'{TOPIC_LEG_STATE}: {err}') from None
        true = legs.length_m - offsets
        excess = np.maximum(true - hi, lo - true)
        i = int(np.argmax(excess))
        if excess[i] > worst:
            worst, worst_leg, worst_t = float(excess[i]), i + 1, legs.stamp_ns * 1e-9
    return worst, worst_leg, worst_t


def _stroke_excess_block(stamp_ns: Any, length_m: Any, offsets: Any, lo: float, hi: float
                         ) -> Stroke:
    """:func:`_stroke_excess_per_message` of (n,) stamps and (n, 6) lengths, vectorised."""
    true = length_m - offsets
    excess = np.maximum(true - hi, lo - true)
    leg = np.argmax(excess, axis=1)                 # per row, as np.argmax of one message
    row_worst = excess[np.arange(len(leg)), leg]
    row_worst = np.where(np.isnan(row_worst), -np.inf, row_worst)   # NaN never wins
    if not len(row_worst):
        return 0.0, 0, 0.0
    j = int(np.argmax(row_worst))                   # the first row with the largest
    if not row_worst[j] > 0.0:
        return 0.0, 0, 0.0
    return float(row_worst[j]), int(leg[j]) + 1, int(stamp_ns[j]) * 1e-9


def _stroke_excess(raw: list[Any], offsets: Any, lo: float, hi: float) -> Stroke:
    """Return the largest stroke excess of raw LegState messages (a block when one layout)."""
    from stewart_ros import wire
    from stewart_ros.topics import TOPIC_LEG_STATE

    try:
        block = wire.decode_leg_state_rows(wire.stack_rows(raw, TOPIC_LEG_STATE))
    except wire.WireError:
        return _stroke_excess_per_message(raw, offsets, lo, hi)
    return _stroke_excess_block(block.stamp_ns, block.length_m, offsets, lo, hi)


def _saturated_steps(bag: str | os.PathLike[str], raw: list[Any]) -> int:
    """ActuatorCurrents messages with a saturated leg (every message, re-sends included)."""
    from stewart_ros import wire
    from stewart_ros.topics import TOPIC_CURRENTS
    from stewart_sim.analysis.load import read_objects

    if not raw:
        return 0
    try:
        flags = wire.decode_currents_rows(wire.stack_rows(raw, TOPIC_CURRENTS)).saturated
        return int(np.count_nonzero(flags.any(axis=1)))
    except wire.WireError:      # not one layout: message objects, as before
        return sum(bool(np.any(np.asarray(m.saturated)))
                   for m in read_objects(bag, [TOPIC_CURRENTS])[TOPIC_CURRENTS])


def bag_facts(bag: str | os.PathLike[str], plant_params: str | os.PathLike[str]
              ) -> dict[str, Any]:
    """Read what the verdict judges from a bag (see the module docstring).

    Parameters
    ----------
    bag
        Bag directory.
    plant_params
        The platform file the plant simulated (strokes and encoder offsets).

    Returns
    -------
    dict
        ``saturated_steps``, ``watchdog_trips``, ``rejected_commands``, ``stroke_excess_m``
        (and the leg and time of the largest), ``legstate_messages``, ``bag`` (the tracking,
        :func:`tracking_facts`, is read from it when a realtime verdict needs it).
    """
    from stewart_model import build_platform, load_params
    from stewart_ros.topics import TOPIC_CURRENTS, TOPIC_LEG_STATE, TOPIC_PLANT_STATUS
    from stewart_sim.analysis.load import _objects_from_raw, _read_raw

    platform = build_platform(load_params(plant_params))
    offsets = np.asarray(platform.encoder_offsets_m, dtype=float)
    raw, types = _read_raw(bag, [TOPIC_LEG_STATE, TOPIC_CURRENTS, TOPIC_PLANT_STATUS])
    worst, worst_leg, worst_t = _stroke_excess(raw[TOPIC_LEG_STATE], offsets,
                                               platform.min_length_m, platform.max_length_m)
    sat = _saturated_steps(bag, raw[TOPIC_CURRENTS])
    trips = rejected = 0
    for m in _objects_from_raw(bag, raw, types, [TOPIC_PLANT_STATUS])[TOPIC_PLANT_STATUS]:
        trips = max(trips, int(m.watchdog_trips))
        rejected = max(rejected, int(m.rejected_commands))
    return {'saturated_steps': sat, 'watchdog_trips': trips, 'rejected_commands': rejected,
            'stroke_excess_m': worst, 'stroke_excess_leg': worst_leg,
            'stroke_excess_time_s': worst_t, 'legstate_messages': len(raw[TOPIC_LEG_STATE]),
            'bag': str(bag)}


def judge(limits: Mapping[str, float], facts: Mapping[str, Any],
          live: Mapping[str, Any] | None = None) -> Verdict:
    """Check the facts of a run against its bounds.

    Parameters
    ----------
    limits
        The run's verdict bounds (``RunSpec.verdict``).
    facts
        :func:`bag_facts` of its bag.
    live
        Wall-clock facts of a DDS run: ``steps``, ``deadline_misses`` and
        ``fresh_command_steps`` (realtime), ``dropped`` (``{topic: published - received}``);
        None for the in-process engine.
    """
    v = Verdict()
    v.checks.append(Check('saturated_steps', int(facts['saturated_steps']),
                          limits['max_saturated_steps'], '',
                          'control steps with a leg at the current limit'))
    v.checks.append(Check('watchdog_trips', int(facts['watchdog_trips']),
                          limits['max_watchdog_trips'], ''))
    v.checks.append(Check('rejected_commands', int(facts['rejected_commands']),
                          limits['max_rejected_commands'], ''))
    excess = float(facts['stroke_excess_m'])
    v.checks.append(Check('stroke_excess_m', excess, limits['max_stroke_excess_m'], 'm',
                          (f"leg {facts.get('stroke_excess_leg')} at "
                           f"t = {facts.get('stroke_excess_time_s', 0.0):.3f} s")
                          if excess > 0 else 'every leg within its stroke'))
    if live is not None:
        if 'deadline_misses' in live:
            v.checks += _realtime_checks(limits, facts, live)
        dropped = {t: int(n) for t, n in (live.get('dropped') or {}).items() if n}
        v.checks.append(Check('dropped_messages', sum(dropped.values()),
                              limits['max_dropped_messages'], '',
                              ', '.join(f'{t}: {n}' for t, n in sorted(dropped.items()))
                              or 'the recorder received every message published'))
    return v


def _realtime_checks(limits: Mapping[str, float], facts: Mapping[str, Any],
                     live: Mapping[str, Any]) -> list[Check]:
    """Return the realtime checks: deadlines, commands answered in time, tracking."""
    steps = max(int(live.get('steps') or 0), 1)
    misses = int(live['deadline_misses'])
    checks = [Check('deadline_miss_fraction', misses / steps,
                    limits['max_deadline_miss_fraction'], '',
                    f'{misses} of {steps} plant steps started more than one period late')]
    if 'fresh_command_steps' in live:
        fresh = int(live['fresh_command_steps'])
        checks.append(Check('fresh_command_fraction', fresh / steps,
                            limits['min_fresh_command_fraction'], '',
                            f'{fresh} of {steps} plant steps applied a command new since the '
                            'step before', bound='min'))
    factor = float(limits['max_tracking_factor'])
    wanted = any(float(limits[f'lockstep_tracking_rms_{u}']) > 0.0 for u in ('m', 'rad'))
    if wanted and 'tracking_rms_m' not in facts and facts.get('bag'):
        facts = {**facts, **tracking_facts(facts['bag'])}
    for unit in ('m', 'rad'):
        lockstep = float(limits[f'lockstep_tracking_rms_{unit}'])
        seen = facts.get(f'tracking_rms_{unit}')
        if lockstep > 0.0 and seen is not None:
            dof, rms = seen
            checks.append(Check(f'tracking_rms_{unit}', float(rms), factor * lockstep, unit,
                                f'{dof}: RMS error; bound = the lockstep result {lockstep:.3g} '
                                f'{unit} x max_tracking_factor {factor:g}'))
    return checks


def tracking_facts(bag: str | os.PathLike[str]) -> dict[str, tuple[str, float]]:
    """Return the worst translation and rotation DOF's RMS tracking error of a bag.

    ``{'tracking_rms_m': (dof, rms_m), 'tracking_rms_rad': (dof, rms_rad)}`` from
    :func:`stewart_sim.analysis.metrics.compute_metrics` (the one home of the definition).
    """
    from stewart_sim.analysis.load import load_run
    from stewart_sim.analysis.metrics import compute_metrics

    tracking = compute_metrics(load_run(bag))['tracking']
    out: dict[str, tuple[str, float]] = {}
    for unit, dofs in (('m', ('x', 'y', 'z')), ('rad', ('roll', 'pitch', 'yaw'))):
        values = [(d, float(tracking[d]['rms_error'])) for d in dofs
                  if tracking.get(d, {}).get('rms_error') is not None]
        if values:
            out[f'tracking_rms_{unit}'] = max(values, key=lambda dv: dv[1])
    return out
