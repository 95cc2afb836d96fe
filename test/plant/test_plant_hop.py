"""The plant's compiled hop (stewart_sim.plant.hop) against the adapter's lockstep path.

Two identical plants: the reference steps every command through
``PlantIO.on_lockstep_command``; the other through :func:`plant_hop` whenever
``PlantIO.hop_ready`` holds (then ``after_hops`` and ``outputs()``), else, and after a
refusal, through ``on_lockstep_command`` with the same bytes. At every step the hop's
LegState equals the reference's first output byte for byte, the outputs are equal, and the
two plants and adapters are equal bit for bit (every array of the core and the model, the
adapter's episodes, recent commands, logs). A refusal leaves every array as it was.
"""
from __future__ import annotations

import math
import struct
from collections import Counter
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stewart_model.actuator import motor_current
from stewart_model.dynamics import inverse_dynamics
from stewart_model.errors import StewartError
from stewart_ros import wire
from stewart_ros.params import resolve_parameters
from stewart_sim.plant import drive_kernel
from stewart_sim.plant import hop as H
from stewart_sim.plant.node import PARAMETERS, make_plant_io, plant_config

#: The run's outputs: every topic on its own period (status every 20 steps, markers,
#: a noisy tracker: its own generator, drawn in outputs()), an end step.
RUN = dict(end_time_s=0.4, status_period_s=0.02, monitor_rate_hz=100.0, marker_rate_hz=50.0,
           tracker_rate_hz=100.0, tracker_noise_m=1e-4)
_Z = np.zeros(6)
_WIRE = H._hop_wire('enhanced')
_TOTAL_END = _WIRE.total_at + 48          # the first byte after the six totals


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def __call__(self, level: str, text: str) -> None:
        self.lines.append((level, text))


def make_io(**given_values: Any):
    log = Log()
    cfg = plant_config(resolve_parameters(PARAMETERS, given_values, node='plant'))
    return make_plant_io(cfg, log)


def command(step: int, currents, model: str = 'enhanced', frame: str = 'world') -> bytes:
    return wire.encode_currents(step * 1_000_000, step, currents, _Z, _Z, [False] * 6, _Z, _Z,
                                _Z, model, frame)


# ---------------------------------------------------------------------------------------------
# Equality of two plants, bit for bit
# ---------------------------------------------------------------------------------------------
_SKIP = {'platform', '_log', '_jit', '_kernel'}


def freeze(value: Any, depth: int = 0) -> Any:
    """Return a comparable image of ``value`` (arrays as bytes, floats as bits)."""
    if isinstance(value, np.ndarray):
        return ('array', value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, np.random.Generator):
        return ('rng', repr(value.bit_generator.state))
    if isinstance(value, float):
        return ('float', struct.pack('<d', value))
    if value is None or isinstance(value, (bool, int, str, bytes)):
        return value
    if isinstance(value, (list, tuple)):
        return tuple(freeze(v, depth) for v in value)
    if isinstance(value, dict):          # in insertion order: the adapter's dicts are ordered
        return tuple((freeze(k), freeze(v, depth)) for k, v in value.items())
    if isinstance(value, (set, frozenset)):
        return frozenset(freeze(v, depth) for v in value)
    if depth < 3 and hasattr(value, '__dict__') and not callable(value):
        return (type(value).__name__,
                tuple((k, freeze(v, depth + 1)) for k, v in sorted(vars(value).items())
                      if k not in _SKIP and not callable(v)))
    return type(value).__name__


def snapshot(io) -> Any:
    """Everything of the adapter, its core, model and tracker (logs included)."""
    return (freeze(io), freeze(io._log.lines), freeze(io.core.kernel_arrays()),
            io.core.step_index)


def assert_same(a, b) -> None:
    sa, sb = snapshot(a), snapshot(b)
    if sa != sb:                         # say which part differs
        for (name, va), (_, vb) in zip(sa[0][1], sb[0][1]):
            assert va == vb, name
    assert sa == sb


# ---------------------------------------------------------------------------------------------
# A run: a leg-space PD through ordinary motion, then a push at the current limit
# ---------------------------------------------------------------------------------------------
class Law:
    """Currents from a plant's readings: hold + PD to a wave; legs 1-3 pushed at the limit."""

    def __init__(self, io, push=(80, 260)) -> None:
        p = io.core.platform
        static = inverse_dynamics(p, _Z, _Z, _Z, 'exact')
        self.hold_a = motor_current(p.params.actuator, static.axial_force_n, 0.0).current_a
        self.limit_a = p.params.actuator.current_limit_a     # within the accepted limit
        self.kp, self.kd = p.params.control.kp_a_per_m, p.params.control.kd_a_s_per_m
        self.rest_m = io.core.measurement.length_m.copy()
        self.push = push

    def __call__(self, io, k: int) -> np.ndarray:
        m = io.core.measurement
        wave = 0.02 * math.sin(2 * math.pi * 5 * k * 1e-3) * np.array([1, -1, 1, -1, 1, -1])
        cur = self.hold_a + self.kp * (self.rest_m + wave - m.length_m) \
            - self.kd * m.velocity_m_s
        cur = np.clip(cur, -self.limit_a, self.limit_a)
        if self.push[0] <= k < self.push[1]:
            cur[:3] = self.limit_a
        return cur


def variant(k: int, cur: np.ndarray) -> bytes:
    """Return the step's command, now and then in a layout the hop may refuse."""
    data = command(k, cur)
    if k % 7 == 3:
        return command(k, cur, model='exact')                 # accepted: model not read
    if k % 11 == 5:
        return command(k, cur, frame='base')                  # refused: another frame
    if k % 13 == 6:
        return data[:2] + b'\x00\x01' + data[4:]              # refused: another header
    if k % 17 == 8:
        return data[:_TOTAL_END]                              # accepted: just long enough
    return data


def step_both(ref, io, hop: H.PlantHop, data: bytes, codes: Counter) -> int:
    """Step the reference by the adapter, ``io`` by the hop when it may; check them equal."""
    expected = ref.on_lockstep_command(data)
    code = 0
    if io.hop_ready:
        hop.begin()
        code = hop.hop(data)
        codes[code if code < 0 else 'plain'] += 1
    if code > 0:
        legs = hop.outbox[:code].tobytes()
        events = int(hop.progress.events[0])
        codes.update(f'event {bit}' for bit in (1, 2, 4) if events & bit)
        assert hop.finish() == 1
        got = (True, io.outputs())
        assert legs == expected[1][0][1]
    else:
        got = io.on_lockstep_command(data)
    assert got == expected
    assert_same(ref, io)
    return code


@pytest.mark.parametrize('soft', [True, False], ids=['soft_limits', 'end_stops'])
def test_hop_steps_a_run_as_the_adapter_does(soft: bool) -> None:
    ref, io = make_io(soft_limits=soft, **RUN), make_io(soft_limits=soft, **RUN)
    # Soft limits: a short push (the drive brakes, holds, releases); else into the end stops.
    hop, law, codes = H.PlantHop(io), Law(ref, (80, 140) if soft else (80, 260)), Counter()
    stops = 0
    while not ref.finished:
        k = ref.step_index
        step_both(ref, io, hop, variant(k, law(ref, k)), codes)
        stops += bool(ref.core.outputs.end_stop_force_n.any())
    assert ref.step_index == io.step_index == 400 and io.finished
    # The hop took most steps, refused the other layouts, and met the plant's events.
    assert codes['plain'] > 150 and codes[H.HOP_FRAME] > 5 and codes[H.HOP_HEADER] > 5
    assert codes['event 4'] == 1                                      # the end step
    if soft:
        assert codes['event 1'] >= 2 and stops == 0
    else:
        assert codes['event 2'] >= 1 and stops > 10
    assert set(codes) <= {'plain', H.HOP_FRAME, H.HOP_HEADER, 'event 1', 'event 2', 'event 4'}
    # After the end: nothing more to hop.
    assert not io.hop_ready
    hop.begin()
    assert hop.hop(command(400, law.hold_a)) == H.HOP_FINISHED


# ---------------------------------------------------------------------------------------------
# Refusals: the state untouched, then the adapter decides
# ---------------------------------------------------------------------------------------------
def _pair(steps: int = 4, **given_values: Any):
    """Two plants after ``steps`` equal steps of ordinary motion; the law and the hop."""
    given_values = given_values or RUN
    ref, io = make_io(**given_values), make_io(**given_values)
    hop, law = H.PlantHop(io), Law(ref)
    for k in range(steps):
        step_both(ref, io, hop, command(k, law(ref, k)), Counter())
    assert io.hop_ready or not steps
    return ref, io, hop, law


def _limit_plus(io) -> float:
    return math.nextafter(io.core.safety.max_command_current_a, math.inf)


def _with_current(data: bytes, leg: int, value: float) -> bytes:
    at = _WIRE.total_at + 8 * leg
    return data[:at] + struct.pack('<d', value) + data[at + 8:]


CASES = {   # name: (message from the step's good one and the plant, the hop's code)
    'next step': (lambda d, k, io, prev: command(k + 1, _totals(d)), H.HOP_STEP),
    'repeat of the last': (lambda d, k, io, prev: prev, H.HOP_STEP),
    'other last step': (lambda d, k, io, prev: command(k - 1, _totals(d) + 1.0), H.HOP_STEP),
    'huge step': (lambda d, k, io, prev: d[:_WIRE.step_at] + b'\xff' * 8
                  + d[_WIRE.step_at + 8:], H.HOP_STEP),
    'nan': (lambda d, k, io, prev: _with_current(d, 4, math.nan), H.HOP_CURRENT),
    'inf': (lambda d, k, io, prev: _with_current(d, 0, -math.inf), H.HOP_CURRENT),
    'beyond the limit': (lambda d, k, io, prev: _with_current(d, 5, _limit_plus(io)),
                         H.HOP_CURRENT),
    'at the limit': (lambda d, k, io, prev: _with_current(
        d, 5, io.core.safety.max_command_current_a), 172),
    'other frame': (lambda d, k, io, prev: command(k, _totals(d), frame='base'), H.HOP_FRAME),
    'frame of one case': (lambda d, k, io, prev: command(k, _totals(d), frame='World'),
                          H.HOP_FRAME),
    'truncated': (lambda d, k, io, prev: d[:_TOTAL_END - 1], H.HOP_SHORT),
    'just long enough': (lambda d, k, io, prev: d[:_TOTAL_END], 172),
    'empty': (lambda d, k, io, prev: b'', H.HOP_SHORT),
    'other model': (lambda d, k, io, prev: command(k, _totals(d), model='exact'), 172),
    'long model': (lambda d, k, io, prev: command(k, _totals(d), model='m' * 300), 172),
    'big endian': (lambda d, k, io, prev: b'\x00\x00\x00\x00' + d[4:], H.HOP_HEADER),
    'header options': (lambda d, k, io, prev: d[:3] + b'\x01' + d[4:], H.HOP_HEADER),
    'longer than kept': (lambda d, k, io, prev: d + bytes(H.MAX_COMMAND_BYTES), H.HOP_BUFFER),
}


def _totals(data: bytes) -> np.ndarray:
    """Return the totals of a command [A]."""
    return wire.decode_currents(data).total_a


@pytest.mark.parametrize('case', sorted(CASES))
def test_a_refused_command_leaves_the_plant_as_it_was(case: str) -> None:
    ref, io, hop, law = _pair()
    k = ref.step_index
    make, expected = CASES[case]
    prev = ref._applied[k - 1]
    data = make(command(k, law(ref, k)), k, io, prev)
    before = snapshot(io)
    hop.begin()
    code = hop.hop(data)
    assert code == expected
    if code < 0:
        assert snapshot(io) == before and hop.progress.steps[0] == 0
        assert hop.finish() == 0 and snapshot(io) == before
    else:
        hop.finish()
        got = (True, io.outputs())
        assert got == ref.on_lockstep_command(data)
        assert_same(ref, io)
    if code < 0:                  # the adapter decides, as for the reference
        assert io.on_lockstep_command(data) == ref.on_lockstep_command(data)
        assert_same(ref, io)
    # ... and the two go on alike (the hop again once the adapter allows it).
    codes: Counter = Counter()
    while ref.step_index < k + 30 and not ref.conflict:
        j = ref.step_index
        step_both(ref, io, hop, command(j, law(ref, j)), codes)
    assert ref.conflict or codes['plain'] > 0 or ref._rejections


def _message_and_mutation():
    return st.tuples(st.integers(0, 400), st.integers(0, 255), st.integers(0, 460),
                     st.sampled_from(['byte', 'cut', 'both']))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_message_and_mutation())
def test_any_bytes_are_hopped_as_the_adapter_applies_them_or_refused(m) -> None:
    """A byte changed anywhere and/or the message cut: the hop is plain exactly when it may.

    Plain: the adapter applies the same bytes to the same step, outputs and state.
    Refused: nothing changed, and only for a message the adapter does not apply or whose
    header, frame or length the hop does not take.
    """
    at, value, cut, how = m
    ref, io, hop, law = _pair(3)
    k = ref.step_index
    data = bytearray(command(k, law(ref, k), model='enhanced'))
    if how in ('byte', 'both') and at < len(data):
        data[at] = value
    if how in ('cut', 'both'):
        data = data[:cut]
    data_b = bytes(data)
    before = snapshot(io)
    hop.begin()
    code = hop.hop(data_b)
    expected = ref.on_lockstep_command(data_b)
    if code > 0:
        hop.finish()
        assert hop.outbox[:code].tobytes() == expected[1][0][1]
        assert (True, io.outputs()) == expected
    else:
        assert snapshot(io) == before
        layout = (data_b[:4] == bytes(_WIRE.header)
                  and data_b[_WIRE.frame_at:_WIRE.frame_at + _WIRE.frame.size]
                  == bytes(_WIRE.frame) and len(data_b) >= _TOTAL_END)
        assert not (expected[0] and layout), f'refused ({code}) what the adapter applies'
        assert io.on_lockstep_command(data_b) == expected
    assert_same(ref, io)


# ---------------------------------------------------------------------------------------------
# The drive's own refusals: whatever it wrote is put back
# ---------------------------------------------------------------------------------------------
def test_a_command_the_drive_rejects_is_refused_with_the_state_restored() -> None:
    _, io, hop, law = _pair()
    k = io.step_index
    cur = np.full(6, 2.5)
    cur[3] = 2.7
    io.core._drive_record['max_command_a'] = 2.6     # the drive stricter than the adapter
    # The drive writes the first legs' currents before it finds leg 4's: the hop must undo it.
    probe = [a.copy() if isinstance(a, np.ndarray) else a for a in io.core.kernel_arrays()]
    status = drive_kernel.plant_drive_step(probe[0], cur, *probe[1:8],
                                           np.zeros((drive_kernel.DRIVE_OUT_ROWS, 6)), True,
                                           True, True)
    assert status == drive_kernel.DRIVE_REJECTED
    assert probe[7].tobytes() != io.core.kernel_arrays()[7].tobytes()
    before = snapshot(io)
    hop.begin()
    assert hop.hop(command(k, cur)) == H.HOP_REJECTED
    assert snapshot(io) == before


def test_a_failed_plant_step_is_refused_with_the_state_restored() -> None:
    _, io, hop, law = _pair()
    x = io.core.kernel_arrays()[0]
    x[6:] = 1e300                                    # no finite state after a step from here
    before = snapshot(io)
    hop.begin()
    data = command(io.step_index, law.hold_a)
    assert hop.hop(data) == H.HOP_FAILED
    assert snapshot(io) == before
    with pytest.raises(StewartError, match='singular|finite'):     # as the reference does
        io.on_lockstep_command(data)


# ---------------------------------------------------------------------------------------------
# Several hops before the adapter hears of them; a pending event; the end of the run
# ---------------------------------------------------------------------------------------------
def test_many_hops_then_after_hops_equal_as_many_commands() -> None:
    """Plain steps only (no tracker: its draws are made by outputs()), more than are kept."""
    given_values = dict(RUN, tracker_rate_hz=0.0)
    ref, io = make_io(**given_values), make_io(**given_values)
    hop, law = H.PlantHop(io), Law(ref, push=(0, 0))
    step_both(ref, io, hop, command(0, law(ref, 0)), Counter())
    hop.begin()
    for k in range(1, 101):
        data = command(k, law(ref, k))
        _, expected = ref.on_lockstep_command(data)
        assert hop.hop(data) > 0 and hop.progress.events[0] == 0
        assert hop.outbox[:172].tobytes() == expected[0][1]
        # The node's next command follows the hop's readings: the same as the reference's.
    assert len(hop.commands()) == 64
    assert hop.finish() == 100
    assert io.outputs() == ref.outputs()
    io.marker_shapes()          # its cache of the base's shape: built by the skipped outputs()
    assert_same(ref, io)
    assert sorted(io._applied) == list(range(37, 101))


def test_an_event_is_pending_until_the_adapter_has_seen_it() -> None:
    ref, io = make_io(end_time_s=0.005), make_io(end_time_s=0.005)
    hop, law = H.PlantHop(io), Law(ref)
    for k in range(4):
        step_both(ref, io, hop, command(k, law(ref, k)), Counter())
    hop.begin()
    data = command(4, law(ref, 4))
    assert hop.hop(data) > 0 and hop.progress.events[0] == H.HOP_EVENT_END_OF_RUN
    before = snapshot(io)
    assert hop.hop(command(5, law.hold_a)) == H.HOP_EVENT_PENDING
    assert snapshot(io) == before
    hop.finish()
    assert io.outputs() == ref.on_lockstep_command(data)[1] and io.finished
    assert_same(ref, io)


# ---------------------------------------------------------------------------------------------
# Stamps past a second; the comparison can fail: a hop with a wrong offset is caught
# ---------------------------------------------------------------------------------------------
#: A plant at 10 Hz: its stamps pass a whole second within a few steps (sec != 0).
SLOW = dict(rate_hz=10.0, substeps=20, status_period_s=0.5)


def _slow_currents(law: Law, k: int) -> np.ndarray:
    return law.hold_a + 0.25 * math.sin(0.7 * k) * np.array([1, -1, 1, -1, 1, -1])


def test_stamps_past_a_second() -> None:
    ref, io, hop, law = _pair(0, **SLOW)
    codes: Counter = Counter()
    for k in range(25):
        step_both(ref, io, hop, command(k, _slow_currents(law, k)), codes)
    assert codes['plain'] == 24
    assert wire.decode_leg_state(io.outputs()[0][1]).stamp_ns == 2_500_000_000


@pytest.mark.parametrize('field, shift', [('readings_at', 8), ('sec_at', 4), ('total_at', 8),
                                          ('step_at', -8), ('nanosec_at', 1),
                                          ('frame_at', 1)])
def test_a_wrong_offset_is_caught(field: str, shift: int) -> None:
    ref, io, hop, law = _pair(1, **SLOW)
    wrong = hop.args.wire._replace(**{field: getattr(hop.args.wire, field) + shift})
    caught = False
    for k in range(1, 15):                # past 1 s: a wrong sec offset shows only there
        hop.begin()
        hop.args = hop.args._replace(wire=wrong)
        data = command(k, _slow_currents(law, k))
        code = hop.hop(data)
        expected = ref.on_lockstep_command(data)
        if code < 0:                      # a valid plain command refused
            caught = True
            break
        caught = caught or hop.outbox[:code].tobytes() != expected[1][0][1]
        hop.finish()
        io.outputs()
        caught = caught or snapshot(io) != snapshot(ref)
    assert caught
