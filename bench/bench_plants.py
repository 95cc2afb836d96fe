"""Plant-steps per second of N plants stepped as one batch, as N grows, 1 thread vs all.

The batch is ``stewart_model.plant_dynamics.PlantBatch``, each size twice: on one thread
(``threads=1``) and split into contiguous chunks on all the CPUs this process may use
(``threads=`` that count; every plant bit for bit the same).

The plants are as-built draws of the default platform (``asbuilt.draw_as_built``, seeds
0..N-1, every per-leg parameter different), each held near the neutral pose by its own
gravity-holding currents plus a small sine (friction on, the exact model, RK4 at 1 ms).
The sizes and thread counts take turns in rounds (a busy machine slows all alike); the
figure per size is the median over rounds of ``N x steps / wall time``. For comparison,
``N = 1`` is also timed as a single ``PlantModel.step`` per step. Nothing is asserted.

Run: ``source tools/env.sh && python bench/bench_plants.py [--sizes 1 10 100 1000]``.
``measure(...)`` returns the figures for ``bench/benchmarks.py``.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from typing import Dict, List, Sequence

import numpy as np

import stewart_model as sm
from stewart_model._threads import available_cpus
from stewart_model.asbuilt import ToleranceSpec, draw_as_built
from stewart_model.plant_dynamics import PlantBatch, PlantModel

#: Tolerances of the drawn platforms (as in the robustness study's spread).
SPEC = ToleranceSpec(base_joint_mm=3.0, top_joint_mm=(2.0, 2.0, 4.0), payload_com_mm=10.0,
                     joint_friction_percent=20.0, screw_friction_percent=20.0,
                     leg_mass_percent=5.0, encoder_offset_mm=2.0)


def _holding_currents(platform: sm.Platform) -> np.ndarray:
    f = sm.inverse_dynamics(platform, np.zeros(6), np.zeros(6), np.zeros(6), 'exact')
    return sm.motor_current(platform, f.axial_force_n, np.zeros(6), np.zeros(6)).current_a


def measure(sizes: Sequence[int] = (1, 10, 100, 1000), plant_steps: int = 20_000,
            rounds: int = 5) -> Dict[str, object]:
    """Measure plant-steps per second of a :class:`PlantBatch` of each size, 1 thread vs all.

    Also of a single :class:`PlantModel`; ``plant_steps`` plant-steps per size, thread count
    and round. ``plant_steps_per_s``: on all the CPUs this process may use (``threads``);
    ``plant_steps_per_s_1thread``: on one.
    """
    nominal = sm.default_params()
    n_max = max(sizes)
    platforms = [sm.build_platform(draw_as_built(nominal, SPEC, seed=s)) for s in range(n_max)]
    hold = np.stack([_holding_currents(p) for p in platforms])
    amp = 0.2 * np.sin(np.arange(6))
    cpus = available_cpus()
    batches = {(n, t): PlantBatch(platforms[:n], threads=t) for n in sizes for t in (1, cpus)}
    single = PlantModel(platforms[0])
    samples: Dict[str, List[float]] = {f'{n}/{t}': [] for n, t in batches}
    samples['single'] = []
    for _ in range(rounds):
        for (n, t), batch in batches.items():
            steps = max(plant_steps // n, 5)
            batch.reset(np.zeros(6))
            cur = hold[:n] + amp
            batch.step(cur)                               # warm (first call, caches)
            t0 = time.perf_counter()
            for k in range(steps):
                batch.step(cur + 0.1 * math.sin(k * 1e-3 * 6.0))
            samples[f'{n}/{t}'].append(n * steps / (time.perf_counter() - t0))
        single.reset(np.zeros(6))
        cur0 = hold[0] + amp
        t0 = time.perf_counter()
        for k in range(plant_steps):
            single.step(cur0 + 0.1 * math.sin(k * 1e-3 * 6.0))
        samples['single'].append(plant_steps / (time.perf_counter() - t0))
    med = {k: statistics.median(v) for k, v in samples.items()}
    return {'plant_steps_per_s': {str(n): med[f'{n}/{cpus}'] for n in sizes},
            'plant_steps_per_s_1thread': {str(n): med[f'{n}/1'] for n in sizes},
            'threads': cpus, 'default_min_plants': PlantBatch.MIN_PLANTS_PER_THREADED_STEP,
            'single_plant_model_steps_per_s': med['single'],
            'us_per_plant_step': {str(n): 1e6 / med[f'{n}/{cpus}'] for n in sizes},
            'us_per_plant_step_1thread': {str(n): 1e6 / med[f'{n}/1'] for n in sizes},
            'rounds': rounds, 'plant_steps_per_round': plant_steps, 'samples': samples}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[1, 10, 100, 1000])
    parser.add_argument('--plant-steps', type=int, default=20_000)
    parser.add_argument('--rounds', type=int, default=5)
    args = parser.parse_args()
    load0 = os.getloadavg()[0]
    res = measure(args.sizes, args.plant_steps, args.rounds)
    print(f'load average {load0:.2f} -> {os.getloadavg()[0]:.2f} (1 min)')
    k = res['threads']
    print(f'  {"N":>6s} {"plant-steps/s, 1 thread":>24s} {f"{k} threads":>12s} '
          f'{"us per plant-step, 1 thread":>28s} {f"{k} threads":>12s}')
    for n, v in res['plant_steps_per_s'].items():
        v1 = res['plant_steps_per_s_1thread'][n]
        print(f'  {n:>6s} {v1:24.0f} {v:12.0f} {1e6 / v1:28.2f} {1e6 / v:12.2f}')
    s = res['single_plant_model_steps_per_s']
    print(f'  single PlantModel.step: {s:.0f} steps/s ({1e6 / s:.2f} us)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
