"""A synthetic bag with a start transient, a static offset and a known coupled motion.

Sampled every 2 ms (``N`` stamps). The demand holds the neutral pose for ``HOLD`` samples (the
profile's start delay), then heaves by a raised cosine of amplitude ``AMP_M`` (0 -> A -> 0).
The true motion:

* during the hold, a start transient: surge rises from 0 with an overshoot to
  ``PEAK_TRANSIENT_M`` and comes to rest at the static offset ``OFFSET[0]`` before the hold ends
  (the other DOFs go straight to their offsets ``OFFSET``, reached at sample ``HOLD // 2``);
* from the motion start on, the offset plus a coupled surge of ``SURGE_RATIO`` times the
  demanded heave and a coupled pitch of ``PITCH_PER_M`` rad per metre of heave; the heave is
  tracked exactly.

So: static offset = ``OFFSET``, coupled surge = ``SURGE_RATIO`` (100 x that in %), while the
measure from the first sample sees the transient peak (``PEAK_TRANSIENT_M``, larger).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

N = 1500
HOLD = 500
DT_NS = 2_000_000
AMP_M = 0.3
SURGE_RATIO = 0.004            # 0.4 % coupled surge
PITCH_PER_M = math.radians(0.2) / AMP_M
OFFSET = np.array([0.020, -0.003, 0.0025, math.radians(0.05), math.radians(-0.5), 0.0])
PEAK_TRANSIENT_M = 0.027       # surge overshoot in the hold (27 mm, above 20 mm + 1.2 mm)
NEUTRAL_M = 1.0


def write_settled_bag(path: Path) -> Path:
    """Write the bag (demand and true motion only) and return its path."""
    from stewart_ros.convert import motion_to_msg
    from stewart_sim.bags import BagWriter, qos_from_values

    stream = [qos_from_values(1, 10, 1, 2)]
    with BagWriter(path, custom_data={'stewart/neutral_height_m': str(NEUTRAL_M)}) as bag:
        bag.add_topic('/platform/demand', 'stewart_interfaces/msg/PlatformMotion', stream)
        bag.add_topic('/platform/true_motion', 'stewart_interfaces/msg/PlatformMotion', stream)
        for k in range(N):
            t = k * DT_NS
            dem = np.zeros(6)
            if k >= HOLD:
                u = (k - HOLD) / (N - 1 - HOLD)
                dem[2] = 0.5 * AMP_M * (1.0 - math.cos(2.0 * math.pi * u))
            if k < HOLD // 2:
                s = k / (HOLD // 2)
                tru = OFFSET * s
                # overshoot: a bump on top of the ramp, peaking at PEAK_TRANSIENT_M
                tru[0] += (PEAK_TRANSIENT_M - OFFSET[0] * 0.5) * math.sin(math.pi * s) ** 2 \
                    if s <= 1.0 else 0.0
            else:
                tru = OFFSET.copy()
            tru = tru + np.array([SURGE_RATIO * dem[2], 0.0, dem[2], 0.0,
                                  PITCH_PER_M * dem[2], 0.0])
            bag.write_message('/platform/demand', t,
                              motion_to_msg(t, dem, np.zeros(6), np.zeros(6), NEUTRAL_M))
            bag.write_message('/platform/true_motion', t,
                              motion_to_msg(t, tru, np.zeros(6), np.zeros(6), NEUTRAL_M))
    return path
