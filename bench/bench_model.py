"""Benchmark of the model's hot paths (issue: stewart_model speed goals).

* batch: inverse kinematics + `enhanced` inverse dynamics (+ actuator current) for N samples;
* single sample, the controller's 1 kHz path: IK + `enhanced` ID + actuator current, latency
  distribution (median, p99) over many calls, and the same for each model;
* the plant step (exact forward dynamics, RK4) per 1 ms step.

Run: ``source tools/env.sh && python bench/bench_model.py [--json out.json]``. Numbers are wall
times on this machine; compare them side by side within one run, never across machines.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from stewart_model import default_platform, inverse_kinematics
from stewart_model.actuator import motor_current
from stewart_model.dynamics import inverse_dynamics


def _demands(n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-1, 1, (n, 6)) * [0.05, 0.05, 0.1, 0.1, 0.1, 0.1] + [0, 0, 0.1, 0, 0, 0]
    twist = rng.uniform(-1, 1, (n, 6)) * [0.2, 0.2, 0.2, 0.3, 0.3, 0.3]
    accel = rng.uniform(-1, 1, (n, 6)) * [0.5, 0.5, 0.5, 1.0, 1.0, 1.0]
    return pose, twist, accel


def _latency_us(fn, repeats: int) -> dict[str, float]:
    for _ in range(50):
        fn()
    samples = np.empty(repeats)
    for k in range(repeats):
        t0 = time.perf_counter_ns()
        fn()
        samples[k] = (time.perf_counter_ns() - t0) / 1e3
    return {'median_us': float(np.median(samples)), 'p99_us': float(np.percentile(samples, 99)),
            'mean_us': float(samples.mean())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--batch', type=int, default=100_000, help='batch size (samples)')
    parser.add_argument('--repeats', type=int, default=2000, help='single-sample calls')
    parser.add_argument('--json', help='write the results here')
    args = parser.parse_args()
    platform = default_platform()
    act = platform.params.actuator
    results: dict[str, object] = {}

    pose, twist, accel = _demands(args.batch)
    for model in ('rigid', 'enhanced'):
        t0 = time.perf_counter()
        kin = inverse_kinematics(platform, pose, twist, accel)
        forces = inverse_dynamics(platform, pose, twist, accel, model=model)
        motor_current(act, forces.axial_force_n, kin.length_rates_m_s, kin.length_accels_m_s2)
        dt = time.perf_counter() - t0
        results[f'batch_{model}_s'] = dt
        print(f'batch IK + {model} ID + current, {args.batch} samples: {dt:.3f} s '
              f'({dt / args.batch * 1e6:.2f} us/sample)')

    p1, v1, a1 = pose[0], twist[0], accel[0]
    for model in ('rigid', 'enhanced', 'exact'):
        def one(model: str = model) -> None:
            kin = inverse_kinematics(platform, p1, v1, a1)
            f = inverse_dynamics(platform, p1, v1, a1, model=model)
            motor_current(act, f.axial_force_n, kin.length_rates_m_s, kin.length_accels_m_s2)
        stats = _latency_us(one, args.repeats if model != 'exact' else args.repeats // 4)
        results[f'single_{model}'] = stats
        print(f'single sample IK + {model} ID + current: median {stats["median_us"]:.0f} us, '
              f'p99 {stats["p99_us"]:.0f} us')

    try:
        from stewart_model.plant_dynamics import PlantModel
        plant = PlantModel(platform)
        f0 = inverse_dynamics(platform, np.zeros(6), np.zeros(6), np.zeros(6), 'exact')
        i0 = motor_current(act, f0.axial_force_n, 0.0).current_a
        stats = _latency_us(lambda: plant.step(i0), 300)
        results['plant_step'] = stats
        print(f'plant step (exact, RK4, 1 ms): median {stats["median_us"]:.0f} us, '
              f'p99 {stats["p99_us"]:.0f} us -> real-time factor '
              f'{1000.0 / stats["median_us"]:.1f}x')
    except ImportError:
        pass
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as out:
            json.dump(results, out, indent=2)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
