"""Offline closed loop (no DDS): plant + controller stepping in one process.

Reports µs per 1 ms step for the plant alone, the controller alone and both, and the real-time
factor (simulated seconds per wall second). Run: ``source tools/env.sh && python
bench/bench_loop.py [--steps 2000] [--model enhanced]``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from stewart_control.controller import Controller, ControllerConfig, Demand, LegMeasurement
from stewart_model import default_platform
from stewart_sim.plant_core import PlantCore
from stewart_sim.profiles import make_profile


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=2000, help='1 ms steps to run')
    parser.add_argument('--model', default='enhanced', help='feedforward model')
    parser.add_argument('--profile', default='roll_13deg', help='trajectory profile')
    args = parser.parse_args()
    platform = default_platform()
    plant = PlantCore(platform)
    ctrl = Controller(platform, ControllerConfig.from_params(
        platform.params, feedforward_model=args.model))
    profile = make_profile(args.profile)
    dt = plant.dt_s
    t_plant = t_ctrl = 0.0
    for k in range(args.steps):
        t = k * dt
        pose, twist, accel = profile.sample(t)
        m = plant.measurement
        t0 = time.perf_counter()
        cmd = ctrl.step(t, Demand(pose, twist, accel),
                        LegMeasurement(m.length_m, m.velocity_m_s, m.force_n))
        t1 = time.perf_counter()
        plant.step(np.asarray(cmd.total_a))
        t2 = time.perf_counter()
        t_ctrl += t1 - t0
        t_plant += t2 - t1
    n = args.steps
    total = t_plant + t_ctrl
    print(f'{n} steps of {dt * 1e3:g} ms, profile {args.profile}, feedforward {args.model}')
    print(f'  plant      {t_plant / n * 1e6:8.0f} us/step')
    print(f'  controller {t_ctrl / n * 1e6:8.0f} us/step')
    print(f'  both       {total / n * 1e6:8.0f} us/step -> real-time factor '
          f'{n * dt / total:.2f}x (goal 50x)')
    err = np.abs(plant.outputs.pose - profile.sample(n * dt)[0])
    print(f'  |pose error| at the end: {np.array2string(err, precision=2)}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
