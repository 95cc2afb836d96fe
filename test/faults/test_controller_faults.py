"""The controller's adapter under realtime faults (no DDS).

The controller's adapter under realtime faults (no DDS): a LegState gap is not a plant reset,
a plant reset is, the demand stream stopping holds or returns to neutral (issue #13, defect 2's
spurious "LegState time went back ... controller reset", and the trajectory/plant faults).
"""
from __future__ import annotations

import numpy as np

from stewart_control.controller_node import make_controller_io, resolve_controller
from stewart_model import build_platform, default_params_path, load_params
from stewart_ros import wire
from stewart_ros.topics import TOPIC_CONTROLLER_STATUS, TOPIC_CURRENTS

PLATFORM = build_platform(load_params(default_params_path()))
MS = 1_000_000


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def __call__(self, level: str, text: str) -> None:
        self.lines.append((level, text))

    def count(self, word: str) -> int:
        return sum(1 for _, t in self.lines if word in t)


def make(**given):
    log = Log()
    s, c, p = resolve_controller({'timing_mode': 'realtime', **given})
    return make_controller_io(s, p, c, log), log


def legs(stamp_ns: int, offset_m: float = 0.0) -> bytes:
    z = np.zeros(6)
    return wire.encode_leg_state(stamp_ns, PLATFORM.neutral_lengths_m + offset_m, z, z)


def demand(stamp_ns: int, z_m: float) -> bytes:
    z = np.zeros(6)
    return wire.encode_motion(stamp_ns, np.array([0, 0, z_m, 0, 0, 0.0]), z, z,
                              PLATFORM.neutral_height_m)


def stamps_of(outputs) -> list[int]:
    return [wire.decode_currents(d).stamp_ns for t, d in outputs if t == TOPIC_CURRENTS]


def test_a_legstate_gap_with_commands_without_feedback_is_not_a_reset() -> None:
    """A LegState gap with commands sent without feedback is not a plant reset.

    The cause of the spurious resets: while LegState was late (a starved controller), the
    supervisor commanded without feedback stamped *ahead* of the LegStates still queued, and
    each of those then looked like time going back. Now the resumed stream continues the core's
    clock (an offset) and nothing is reset — integrators keep their value.
    """
    io, log = make(ki_a_per_m_s=2700.0)
    io.on_realtime_demand(demand(0, 0.01))
    step = 0
    for k in range(200):                       # a steady stream with a tracking error
        io.on_realtime_legs(legs(k * MS), step)
        step += 1
    # 150 ms without LegState (wall): commands without feedback, stamped with the estimate.
    stale = []
    for age_ms in range(101, 251, 1):
        out = io.on_realtime_stale(age_ms * MS, step)
        stale += stamps_of(out)
        step += 1
    assert stale == sorted(stale) and stale[-1] == 199 * MS + 250 * MS   # no runaway stamps
    # The LegStates of that time arrive late (queued), stamped before the stale commands.
    for k in range(200, 260):
        out, _ = io.on_realtime_legs(legs(k * MS), step)
        assert stamps_of(out) == [k * MS]       # the command carries the LegState's stamp
        step += 1
    # Neither the adapter nor the core (its own "time went back ... controller reset" event)
    # saw time go back.
    assert log.count('went back') == 0 and log.count('controller reset') == 0


def test_a_plant_reset_resets_the_controller_once() -> None:
    io, log = make()
    io.on_realtime_demand(demand(0, 0.0))
    for k in range(100):
        io.on_realtime_legs(legs(k * MS, 0.002), k)
    io.on_realtime_legs(legs(0), 100)           # the plant restarted at t = 0
    assert log.count('LegState time went back') == 1
    for k in range(1, 50):
        io.on_realtime_legs(legs(k * MS), 100 + k)
    assert log.count('LegState time went back') == 1


def test_stopped_demand_stream_holds_the_last_demand_at_rest() -> None:
    io, log = make()
    for k in range(50):
        io.on_realtime_demand(demand(k * MS, 0.02 * k / 50))
        io.on_realtime_legs(legs(k * MS), k)
    status = io.set_demand_source('hold')
    assert status is not None and log.count('holding the last demand at rest') == 1
    last = io.last[2]
    held = last.demanded_length_m.copy()
    for k in range(50, 80):
        out, _ = io.on_realtime_legs(legs(k * MS), k)
        cmd = io.last[2]
        np.testing.assert_allclose(cmd.demanded_length_m, held, atol=1e-9)
        assert np.allclose(cmd.demanded_velocity_m_s, 0.0)
    assert io.set_demand_source('stream') is not None        # a fresh demand resumes


def test_stopped_demand_stream_returns_smoothly_to_neutral() -> None:
    io, _ = make(neutral_return_s=0.2)
    for k in range(20):
        io.on_realtime_demand(demand(k * MS, 0.05))
        io.on_realtime_legs(legs(k * MS), k)
    io.set_demand_source('neutral')
    lengths = []
    for k in range(20, 320):
        io.on_realtime_legs(legs(k * MS), k)
        lengths.append(io.last[2].demanded_length_m.copy())
    lengths = np.array(lengths)
    np.testing.assert_allclose(lengths[-1], PLATFORM.neutral_lengths_m, atol=1e-9)
    steps = np.abs(np.diff(lengths, axis=0)).max()
    assert steps < 0.05 * 1.875 / 200 * 1.2      # quintic: peak rate 1.875 * 50 mm / 0.2 s
    assert np.all(np.diff(lengths[:, 0]) <= 1e-12)             # monotonic, no overshoot


def status_of(outputs):
    from rclpy.serialization import deserialize_message
    from stewart_interfaces.msg import ControllerStatus
    found = [deserialize_message(d, ControllerStatus) for t, d in outputs
             if t == TOPIC_CONTROLLER_STATUS]
    return found[-1] if found else None


def test_absurd_demands_are_counted_and_logged_once_per_episode() -> None:
    """Absurd (1e300) demands: counted and logged per episode like NaN ones.

    Issue #25 item 4: they were held but not counted in rejected_demands (NaN ones are), and
    only the first of four absurd episodes was logged.
    """
    io, log = make()
    step = 0
    rejected = 0
    for episode in range(4):
        for bad in range(5):            # an episode of 5 absurd demands, one step each
            io.on_realtime_demand(demand(step * MS, 1e300))
            io.on_realtime_legs(legs(step * MS), step)
            step += 1
            rejected += 1
        io.on_realtime_demand(demand(step * MS, 0.0))       # valid again: the episode ends
        out, _ = io.on_realtime_legs(legs(step * MS), step)
        step += 1
        assert status_of(out) is not None and 'valid again' in status_of(out).message
    assert log.count('physically absurd') == 4
    # Counted like NaN demands (the core's), in the status every reader sees.
    io.on_realtime_demand(demand(step * MS, float('nan')))
    out, _ = io.on_realtime_legs(legs(step * MS), step)
    status = status_of([(TOPIC_CONTROLLER_STATUS, io.status())])
    assert status.rejected_demands == rejected + 1


def sine_demand(stamp_ns: int) -> bytes:
    """Encode a 5 cm heave at 2 rad/s with a 0.1 rad roll at 3 rad/s (exact derivatives)."""
    t = stamp_ns * 1e-9
    pose = np.array([0.0, 0.0, 0.05 * np.sin(2 * t), 0.1 * np.sin(3 * t), 0.0, 0.0])
    twist = np.array([0.0, 0.0, 0.1 * np.cos(2 * t), 0.3 * np.cos(3 * t), 0.0, 0.0])
    accel = np.array([0.0, 0.0, -0.2 * np.sin(2 * t), -0.9 * np.sin(3 * t), 0.0, 0.0])
    return wire.encode_motion(stamp_ns, pose, twist, accel, PLATFORM.neutral_height_m)


def commanded(io, demand_lag_steps: int, steps=range(200, 260)) -> np.ndarray:
    """Return the currents of ``steps``, each LegState finding a demand that many steps old."""
    out = []
    for k in steps:
        io.on_realtime_demand(sine_demand((k - demand_lag_steps) * MS))
        o, _ = io.on_realtime_legs(legs(k * MS), k)
        out.append([wire.decode_currents(d).total_a for t, d in o if t == TOPIC_CURRENTS][0])
    return np.array(out)


def test_a_realtime_demand_a_step_old_is_carried_to_the_legstate_time() -> None:
    """Realtime pairs a LegState with the demand of its own time, as lockstep does.

    The demand the controller finds is usually a step old (published when the trajectory sees
    the same clock tick). Carried by its velocity and acceleration, the pose is the exact
    demand's to third order and the twist to second; the acceleration is held (the jerk is not
    sent), a first-order error of the feedforward: measured 1.0e-3 A here against 0.090 A for the
    held demand (demand_carry_s 0, a step's lag). A demand farther than demand_carry_s is
    carried by demand_carry_s and no farther (the stream stopped: the demand stops there).
    """
    exact = commanded(make()[0], 0)
    carried = commanded(make()[0], 1)
    held = commanded(make(demand_carry_s=0.0)[0], 1)
    assert np.max(np.abs(held - exact)) > 0.05                 # a step's lag matters [A]
    assert np.max(np.abs(carried - exact)) < 0.02 * np.max(np.abs(held - exact))
    from stewart_model.rotations import carry_motion
    io = make(demand_carry_s=0.0025)[0]
    commanded(io, 3, steps=[300])                              # 3 ms old: carried 2.5 ms
    old = wire.decode_motion(sine_demand(297 * MS), PLATFORM.neutral_height_m)
    expected, _ = carry_motion(old.pose, old.twist, old.accel, 0.0025)
    np.testing.assert_array_equal(io.carried_pose, expected)
    assert np.max(np.abs(expected - old.pose)) > 1e-5          # it did move [m, rad]
