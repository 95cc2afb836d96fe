"""The compiled lockstep hop: the reference path's messages, byte for byte, whatever comes in.

Two identical adapters take the same inputs: one the reference path (``on_lockstep_demand``,
``on_lockstep_legs``), the other the compiled hop where it accepts a LegState
(``ControllerHop.take``: currents, then ``after_hop``'s outputs) and the reference path where
it refuses. After every input the two must have published the same bytes in the same order
and report the same status. The inputs are a heave-and-roll demand with LegStates of a
lagging platform, and faults at chosen steps: demands that saturate legs (and change which),
non-finite and absurd demands and readings, a late demand, another frame_id, a truncated
LegState, a repeated stamp, stamps off the grid, a LegState back in time (a plant reset), a
change of the feedforward model.
"""
from __future__ import annotations

import math
from collections import Counter
from typing import Dict, List, NamedTuple

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from stewart_control import hop as H
from stewart_control.controller import Controller, ControllerConfig
from stewart_control.controller_io import ControllerIO, ControllerIOConfig
from stewart_model.kinematics import inverse_kinematics
from stewart_ros import wire
from stewart_ros.topics import TOPIC_CURRENTS

DT_NS = 1_000_000
K0 = 1_850                  # the first step: the stamps' seconds change (1 -> 2) in the run
ITERATIONS = 320
SATURATION_STEPS = 15       # a 'saturate' fault's window of large demands
MODELS = ('rigid', 'exact', 'none', 'enhanced_paper', 'enhanced')
FAULTS = ('saturate', 'nan_demand', 'absurd_demand', 'late_demand', 'nan_reading',
          'absurd_reading', 'frame', 'truncated', 'repeat', 'off_grid_pending',
          'off_grid_step', 'time_back', 'model')

#: A schedule that visits every fault (the fixed scenario; hypothesis draws others).
FULL_SCHEDULE = {12: 'saturate', 40: 'nan_demand', 55: 'absurd_demand', 70: 'late_demand',
                 85: 'nan_reading', 100: 'absurd_reading', 115: 'frame', 130: 'truncated',
                 145: 'repeat', 160: 'off_grid_pending', 175: 'off_grid_step',
                 190: 'model', 200: 'saturate', 230: 'time_back', 260: 'model',
                 270: 'saturate'}


class Case(NamedTuple):
    """One scenario's settings."""

    schedule: Dict[int, str]
    lookahead: int = 30         # demands sent this many steps ahead, in blocks of 10
    capacity: int = H.DEMAND_CAPACITY
    monitor_every: int = 10
    status_every: int = 37


def _adapter(platform, params, case: Case, log: List[str]) -> ControllerIO:
    core = Controller(platform, ControllerConfig.from_params(params))
    return ControllerIO(core, ControllerIOConfig(DT_NS, case.monitor_every, case.status_every),
                        lambda level, text: log.append(text))


def _motion(k: int, schedule: Dict[int, str]):
    """Return the demand of step ``k``: heave and roll, large within a 'saturate' window."""
    t = k * DT_NS * 1e-9
    w = 2.0 * math.pi * 2.0
    pose = np.array([0.0, 0.0, 0.03 * math.sin(w * t), 0.02 * math.sin(w * t), 0.0, 0.0])
    twist = np.array([0.0, 0.0, 0.03 * w * math.cos(w * t), 0.02 * w * math.cos(w * t), 0, 0])
    accel = np.array([0.0, 0.0, -0.03 * w * w * math.sin(w * t),
                      -0.02 * w * w * math.sin(w * t), 0.0, 0.0])
    for s, fault in schedule.items():
        if fault == 'saturate' and s <= k < s + SATURATION_STEPS:
            # all legs, then some of them (the roll's sign changes which): the flags vary
            accel += [0.0, 0.0, 45.0 if k < s + 5 else 0.0, 400.0 * math.sin(k - s), 0.0, 0.0]
    if schedule.get(k) == 'nan_demand':
        pose[1] = math.nan
    if schedule.get(k) == 'absurd_demand':
        accel[2] = 1e7
    return pose, twist, accel


class Plant:
    """LegStates of a platform that follows the demand 3 ms late, with a small ripple."""

    def __init__(self, platform, k0: int, n: int) -> None:
        self.k0 = k0
        t = (k0 + np.arange(n) - 3) * DT_NS * 1e-9
        w = 2.0 * math.pi * 2.0
        pose = np.zeros((n, 6))
        twist = np.zeros((n, 6))
        pose[:, 2], pose[:, 3] = 0.03 * np.sin(w * t), 0.02 * np.sin(w * t)
        twist[:, 2], twist[:, 3] = 0.03 * w * np.cos(w * t), 0.02 * w * np.cos(w * t)
        kin = inverse_kinematics(platform, pose, twist)
        ripple = 2e-4 * np.sin(0.37 * np.arange(n)[:, None] + np.arange(6))
        self.length_m = kin.lengths_m + ripple
        self.velocity_m_s = kin.length_rates_m_s + 10.0 * ripple
        self.force_n = 800.0 + 1e5 * ripple

    def legs(self, k: int, stamp_ns: int, frame: str = 'world', **change) -> bytes:
        i = k - self.k0
        length, velocity, force = (self.length_m[i].copy(), self.velocity_m_s[i].copy(),
                                   self.force_n[i].copy())
        for name, (j, value) in change.items():
            {'length': length, 'velocity': velocity, 'force': force}[name][j] = value
        return wire.encode_leg_state(stamp_ns, length, velocity, force, frame)


class Pair:
    """The reference adapter and the hopped one, fed the same inputs, compared after each."""

    def __init__(self, platform, params, case: Case, hop_cls=H.ControllerHop) -> None:
        self.logs: tuple = ([], [])
        self.ref = _adapter(platform, params, case, self.logs[0])
        self.io = _adapter(platform, params, case, self.logs[1])
        self.hop = hop_cls(self.io, capacity=case.capacity)
        self.codes: Counter = Counter()
        self.mismatches = 0

    def _compare(self, ref: list, got: list) -> None:
        same = ref == got and self.ref.status() == self.io.status() and \
            self.ref.last_step == self.io.last_step and \
            self.ref.waiting_for_demand_ns == self.io.waiting_for_demand_ns and \
            self.ref.saturated_any == self.io.saturated_any
        self.mismatches += not same

    def demand(self, data: bytes) -> None:
        self._compare(self.ref.on_lockstep_demand(data), self.hop.on_demand(data))

    def legs(self, data: bytes) -> None:
        ref = self.ref.on_lockstep_legs(data)
        n = len(data)
        self.hop.inbox[:n] = np.frombuffer(data, dtype=np.uint8)
        code = self.hop.hop(self.hop.inbox, n)
        self.codes[code if code < 0 else 'hopped'] += 1
        self.codes['hopped saturated'] += code > 0 and self.io.saturated_any
        if code > 0:
            step = self.io.last_step + 1
            got = [(TOPIC_CURRENTS, self.hop.outbox[:code].tobytes())] + \
                self.io.after_hop(step * DT_NS, step)
        else:
            got = self.io.on_lockstep_legs(data)
        self._compare(ref, got)


def _steps(case: Case) -> List[int]:
    """Return the step of each iteration (a time back: 5 steps back, then on from 2 after)."""
    steps, k = [], K0
    for i in range(ITERATIONS):
        steps.append(k)
        k += -3 if case.schedule.get(i) == 'time_back' and k >= K0 + 6 else 1
    return steps


def run(platform, params, case: Case, hop_cls=H.ControllerHop) -> Pair:
    """Step the scenario of ``case`` through a :class:`Pair`.

    ``case.schedule`` is by iteration; the demands' faults go with the iteration's step.
    """
    pair = Pair(platform, params, case, hop_cls)
    plant = Plant(platform, K0, ITERATIONS + case.lookahead + 20)
    z0 = pair.ref.neutral_height_m
    steps = _steps(case)
    by_step = {steps[i]: f for i, f in case.schedule.items()}
    late = {steps[i] for i, f in case.schedule.items() if f == 'late_demand'}
    models = iter(MODELS * 4)
    sent = K0 - 1                               # demands sent through this step

    def send(k: int) -> None:
        pose, twist, accel = _motion(k, by_step)
        pair.demand(wire.encode_motion(k * DT_NS, pose, twist, accel, z0))

    for i, k in enumerate(steps):
        if sent < k + case.lookahead:           # a block of demands at a time
            for j in range(sent + 1, k + case.lookahead + 11):
                if j not in late:
                    send(j)
            sent = k + case.lookahead + 10
        fault = case.schedule.get(i) if i > 0 else None
        if fault == 'model':
            model = next(models)
            pair.ref.core.set_feedforward_model(model)
            pair.io.core.set_feedforward_model(model)
        if fault == 'time_back' and k >= K0 + 6:
            _time_back(pair, plant, k, send)
            sent = k - 4                        # the adapter dropped the later ones
            continue
        _fault_before(fault, pair, plant, k, z0)
        if fault != 'off_grid_step':
            pair.legs(plant.legs(k, k * DT_NS))
        if fault == 'late_demand':
            send(k)
        if fault == 'repeat':
            pair.legs(plant.legs(k, k * DT_NS))
    return pair


def _fault_before(fault, pair: Pair, plant: Plant, k: int, z0: float) -> None:
    """Send the inputs a fault sends before the step's own LegState."""
    stamp = k * DT_NS
    if fault == 'nan_reading':
        pair.legs(plant.legs(k, stamp, velocity=(2, math.nan)))
    elif fault == 'absurd_reading':
        pair.legs(plant.legs(k, stamp, force=(4, 1e9)))
    elif fault == 'frame':
        pair.legs(plant.legs(k, stamp, frame='base_link'))
    elif fault == 'truncated':
        pair.legs(plant.legs(k, stamp)[:100])
    elif fault == 'off_grid_pending':           # no demand of its stamp: waits, replaced
        pair.legs(plant.legs(k, stamp + 3))
    elif fault == 'off_grid_step':              # the step computed at a stamp off the grid
        off = stamp + DT_NS // 2 - 1
        pose, twist, accel = _motion(k, {})
        pair.demand(wire.encode_motion(off, pose, twist, accel, z0))
        pair.legs(plant.legs(k, off))


def _time_back(pair: Pair, plant: Plant, k: int, send) -> None:
    """Reset the plant 5 steps back: its demands again, the second one late."""
    back = k - 5
    send(back)
    pair.legs(plant.legs(back, back * DT_NS))       # time back: the core resets
    # The adapter dropped this step's demand, the hop's ring still has it: not hopped.
    pair.legs(plant.legs(back + 1, (back + 1) * DT_NS))
    send(back + 1)                                  # ... computed now, by the adapter


def _legstates(pair: Pair) -> int:
    return sum(n for code, n in pair.codes.items() if code != 'hopped saturated')


def _expect_hopped(pair: Pair, fraction: float = 0.6) -> None:
    steps = _legstates(pair)
    assert pair.codes['hopped'] >= fraction * steps, pair.codes


# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def full_run(platform, params):
    return run(platform, params, Case(FULL_SCHEDULE))


def test_every_output_is_the_reference_path_s(full_run):
    assert full_run.mismatches == 0
    assert full_run.logs[0] == full_run.logs[1]
    _expect_hopped(full_run)


def test_the_faults_are_refused_for_their_reasons(full_run):
    codes = full_run.codes
    for code in (H.HOP_NOT_READY, H.HOP_LAYOUT, H.HOP_STAMP, H.HOP_READINGS, H.HOP_DEMAND,
                 H.HOP_EVENT, H.HOP_SATURATION):
        assert codes[code] > 0, (code, codes)
    # the model changes: the hop refreshed itself, nothing went stale
    assert codes[H.HOP_STALE] == 0
    assert full_run.ref.core.config.feedforward_model == MODELS[1]
    # saturated steps were hopped (saturated_before True)
    assert codes['hopped saturated'] >= 10
    logs = ' '.join(full_run.logs[0])
    assert 'time went back' in logs and 'arrived twice' in logs and 'not a multiple' in logs


def test_a_ring_smaller_than_the_look_ahead_refuses_but_stays_equal(platform, params):
    pair = run(platform, params, Case({30: 'saturate', 90: 'model'}, lookahead=40,
                                      capacity=16))
    assert pair.mismatches == 0
    assert pair.codes['hopped'] == 0 and pair.codes[H.HOP_NO_DEMAND] > 0


class _Shifted(H.ControllerHop):
    """A hop with one offset wrong (``shift`` = (part, field, bytes)): the test must see it."""

    shift: tuple = ('currents', 'step_at', 8)

    def _build(self) -> H.HopArgs:
        args = super()._build()
        part, name, by = self.shift
        wire_part = getattr(args, part)
        return args._replace(**{part: wire_part._replace(
            **{name: getattr(wire_part, name) + by})})


@pytest.mark.parametrize('shift', [
    ('currents', 'sec_at', 1), ('currents', 'nanosec_at', 1), ('currents', 'step_at', 1),
    ('currents', 'currents_at', 8), ('currents', 'saturated_at', 1),
    ('currents', 'demanded_at', 8), ('legs', 'readings_at', 8), ('legs', 'sec_at', 4),
    ('legs', 'nanosec_at', 1)])
def test_a_wrong_offset_is_caught(platform, params, shift):
    cls = type('Shifted', (_Shifted,), {'shift': shift})
    pair = run(platform, params, Case(FULL_SCHEDULE), cls)
    steps = _legstates(pair)
    assert pair.mismatches > 0 or pair.codes['hopped'] < 0.6 * steps


def test_a_replaced_kernel_is_stale_for_compiled_callers(platform, params):
    pair = Pair(platform, params, Case({}))
    old = pair.hop.args
    pair.io.core.set_feedforward_model('rigid')
    assert pair.hop.stale
    new = pair.hop.refresh()
    assert not pair.hop.stale and new.currents.model_code != old.currents.model_code
    assert H.run_hop(pair.hop.inbox, 0, 1, False, old, pair.hop.outbox) == H.HOP_STALE
    # kernel and template of different models (put together by hand): refused too
    mixed = new._replace(currents=old.currents)
    assert H.run_hop(pair.hop.inbox, 0, 1, False, mixed, pair.hop.outbox) == H.HOP_STALE


def test_the_ring_stores_whole_steps_only(platform, params):
    ring = H.DemandRing(DT_NS, capacity=8)
    motion = wire.Motion(3 * DT_NS + 1, np.zeros(6), np.zeros(6), np.zeros(6))
    assert not ring.put(motion)
    assert ring.put(wire.Motion(11 * DT_NS, np.ones(6), np.zeros(6), np.full(6, 2e6)))
    assert ring.slots.step[3] == 11 and ring.slots.plain[3] == 0      # beyond DEMAND_BOUNDS
    np.testing.assert_array_equal(ring.slots.motion[3, 0], np.ones(6))


@settings(max_examples=12, deadline=None, derandomize=True)
@given(schedule=st.dictionaries(st.integers(1, ITERATIONS - 1), st.sampled_from(FAULTS),
                                max_size=10),
       lookahead=st.integers(1, 45), capacity=st.sampled_from([32, 64, H.DEMAND_CAPACITY]),
       monitor_every=st.sampled_from([1, 7, 10]), status_every=st.sampled_from([1, 13, 37]))
def test_any_schedule_of_faults_gives_the_reference_path_s_outputs(
        platform, params, schedule, lookahead, capacity, monitor_every, status_every):
    pair = run(platform, params, Case(schedule, lookahead, capacity, monitor_every,
                                      status_every))
    assert pair.mismatches == 0
    assert pair.logs[0] == pair.logs[1]
