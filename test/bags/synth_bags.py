"""Synthetic bags with closed-form signals, written with BagWriter from stewart_interfaces types.

``heave_bag``: a raised-cosine heave demand of amplitude A = 0.3 m over T = 2 s sampled at
500 Hz (N = 1000 stamps t_k = k * 2 ms); the true motion follows it with

* surge x = 2 % of the demanded heave excursion (coupled 2 %),
* heave error e sin(2 pi k / 100), e = 1 mm (RMS e / sqrt(2) over 10 whole periods),
* roll = 0.1 deg per 0.3 m of heave (angular coupling with no angular demand),

currents ff_i = (i + 1) sin(2 pi k / 100) A, fb_i = 0.5 A, leg 1 saturated on steps 100-109 and
300-304 (2 events, 15 steps), forces 1000 + 100 (i + 1) cos(2 pi k / 100) N, and two watchdog
trips (at t = 1.0 s and 1.6 s). One LegState is published twice (a re-publish while waiting).

``roll_bag``: raised-cosine roll of 13 deg with a sway of 2 mm per degree of roll.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

N = 1000
DT_NS = 2_000_000
AMP_M = 0.3
ERR_M = 1e-3
SURGE_RATIO = 0.02
ROLL_PER_HEAVE_RAD = math.radians(0.1) / AMP_M
NEUTRAL_M = 1.0
ROLL_AMP_RAD = math.radians(13.0)
SWAY_M_PER_DEG = 2e-3
SAT_STEPS = list(range(100, 110)) + list(range(300, 305))
WATCHDOG_AT = {500: 1, 800: 2}  # sample index -> trips counter from then on


def raised_cosine(k: np.ndarray | int, amp: float) -> np.ndarray:
    """amp/2 (1 - cos(2 pi k / N)): 0 -> amp (at k = N/2) -> 0."""
    return 0.5 * amp * (1.0 - np.cos(2.0 * np.pi * np.asarray(k) / N))


def write_synthetic_bag(path: Path, kind: str = 'heave', *, perturb: float = 0.0) -> Path:
    """Write a synthetic run bag; ``perturb`` (A) is added to leg 3's total current at k=400."""
    from stewart_ros.convert import legs_to_msg, motion_to_msg
    from stewart_interfaces.msg import ActuatorCurrents, ControllerStatus, PlantStatus
    from stewart_sim.bags import BagWriter, qos_from_values

    stream = [qos_from_values(1, 10, 1, 2)]
    latched = [qos_from_values(1, 1, 1, 1)]
    with BagWriter(path, custom_data={'stewart/neutral_height_m': str(NEUTRAL_M)}) as bag:
        bag.add_topic('/platform/demand', 'stewart_interfaces/msg/PlatformMotion', stream)
        bag.add_topic('/platform/true_motion', 'stewart_interfaces/msg/PlatformMotion', stream)
        bag.add_topic('/legs/currents', 'stewart_interfaces/msg/ActuatorCurrents', stream)
        bag.add_topic('/legs/state', 'stewart_interfaces/msg/LegState', stream)
        bag.add_topic('/plant/status', 'stewart_interfaces/msg/PlantStatus', latched)
        bag.add_topic('/controller/status', 'stewart_interfaces/msg/ControllerStatus', latched)
        trips = 0
        for k in range(N):
            t = k * DT_NS
            s = math.sin(2 * math.pi * k / 100)
            c = math.cos(2 * math.pi * k / 100)
            dem = np.zeros(6)
            tru = np.zeros(6)
            if kind == 'heave':
                dem[2] = raised_cosine(k, AMP_M)
                tru[2] = dem[2] + ERR_M * s
                tru[0] = SURGE_RATIO * dem[2]
                tru[3] = ROLL_PER_HEAVE_RAD * dem[2]
            else:
                dem[3] = raised_cosine(k, ROLL_AMP_RAD)
                tru[3] = dem[3]
                tru[1] = SWAY_M_PER_DEG * math.degrees(dem[3])
            twist = np.zeros(6)
            twist[2] = 0.1 * c
            bag.write_message('/platform/demand', t,
                              motion_to_msg(t, dem, twist, np.zeros(6), NEUTRAL_M))
            bag.write_message('/platform/true_motion', t,
                              motion_to_msg(t, tru, twist, np.zeros(6), NEUTRAL_M))
            cur = ActuatorCurrents()
            cur.header.stamp.sec, cur.header.stamp.nanosec = divmod(t, 1_000_000_000)
            cur.step = k
            ff = [(i + 1) * s for i in range(6)]
            fb = [0.5] * 6
            cur.feedforward_a = ff
            cur.feedback_a = fb
            total = [a + b for a, b in zip(ff, fb)]
            if k == 400:
                total[2] += perturb
            cur.total_a = total
            cur.saturated = [k in SAT_STEPS] + [False] * 5
            cur.demanded_force_n = [10.0 * (i + 1) for i in range(6)]
            cur.feedforward_model = 'rigid'
            bag.write_message('/legs/currents', t, cur)
            legs = legs_to_msg(t, [1.2] * 6, [0.0] * 6,
                               [1000 + 100 * (i + 1) * c for i in range(6)])
            bag.write_message('/legs/state', t, legs)
            if k == 10:  # re-published while waiting: same stamp, same content
                bag.write_message('/legs/state', t + 1000, legs)
            trips = WATCHDOG_AT.get(k, trips)
            if k % 100 == 0 or k in WATCHDOG_AT:
                ps = PlantStatus()
                ps.header.stamp = legs.header.stamp
                ps.watchdog_trips = trips
                ps.mode = PlantStatus.MODE_SAFE_STATE if k in WATCHDOG_AT else 0
                ps.step = k
                bag.write_message('/plant/status', t, ps)
                cs = ControllerStatus()
                cs.header.stamp = legs.header.stamp
                cs.saturation_events = 2 if k >= 300 else (1 if k >= 100 else 0)
                bag.write_message('/controller/status', t, cs)
    return path
