"""Side-by-side benchmark of our plant step and MuJoCo on the same mechanism ("Speed of the cores").

Goal (measured, never asserted): our plant step (exact model, compiled RK4, 1 ms, friction on)
costs at most 0.5x MuJoCo's RK4 step at 1 ms on the same mechanism at equal accuracy.

What is measured
----------------
* **Accuracy, friction off** (MuJoCo's ``frictionloss`` is not the model's load-dependent
  joint friction nor the screw's efficiency, so the physics are compared without friction):
  both simulators start at the neutral pose at rest and take the same motor-current history
  for 1 s (zero-order hold per 1 ms step): the exact gravity-holding currents plus six smooth
  sines (0.2-0.3 A, 1-2.5 Hz, ramped in over 0.1 s; the platform moves ~0.1 m and ~5 deg,
  the legs stay inside the stroke). Each trajectory is compared every 1 ms against

  - our exact model integrated by ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10, atol
    1e-12, one call per held-current interval) on the numpy path's derivative
    (``plant_state_derivative``, written separately from the compiled step), as
    ``test/model/test_plant_dynamics.py::test_rk4_matches_solve_ivp`` does, and
  - MuJoCo's own reference: RK4 at 10 us with the same constraint softness.

  Reported: max position error of ``p`` [m] and max rotation-error angle [rad], and the
  largest distance between the two points of a ``connect`` constraint (MuJoCo's equality
  constraints are soft; ``bench/mujoco_model.py`` says how they are tuned).
  MuJoCo RK4 at 1 ms and the reference at 10 us, MuJoCo ``Euler`` and ``implicitfast`` at
  1 ms for reference, both loop closures (``ujoint``, ``spherical``). Also our plant with
  friction on vs DOP853 with friction on (the setting the timing goal is about).
* **Timing**: per-step wall time of our ``PlantModel.step`` (compiled, friction on and
  off) and of ``mj_step`` (RK4 1 ms, both variants, with and without ``frictionloss``; Euler
  and implicitfast 1 ms for reference), in one process, taking turns in blocks of ``block``
  steps so machine load affects all alike; each simulator runs along the current history
  above (reset every second, outside the timed region). Median, p99 and mean per step.

Run: ``source tools/env.sh && python bench/bench_mujoco.py [--json out.json]``
(needs ``bench/requirements-bench.txt``). ``measure(...)`` returns the same dict for a
combined benchmark script. Compare numbers within one run only.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform as _host
import sys
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mujoco_model as mm  # noqa: E402  (bench-local module)

import stewart_model as sm  # noqa: E402
from stewart_model.plant_dynamics import PlantModel, plant_state_derivative  # noqa: E402
from stewart_model.rotations import rotation_matrix  # noqa: E402

#: Goal of the issue: our step / MuJoCo RK4 step.
GOAL_RATIO = 0.5

Stats = Dict[str, float]


def frictionless(platform: sm.Platform) -> sm.Platform:
    """``platform`` with joint friction and screw friction set to zero."""
    d = sm.params_to_dict(platform.params)
    d['joint_friction']['spherical_m'] = 0.0
    d['joint_friction']['universal_m'] = 0.0
    d['actuator']['screw_friction_coefficient'] = 0.0
    return sm.build_platform(sm.params_from_dict(d))


def current_history(platform: sm.Platform, steps: int = 1000, dt_s: float = 1e-3) -> np.ndarray:
    """Motor currents (steps, 6) [A]: the gravity-holding currents of ``platform`` (exact
    model, at rest at the neutral pose) plus six smooth sines ramped in over 0.1 s."""
    f0 = sm.inverse_dynamics(platform, np.zeros(6), np.zeros(6), np.zeros(6), 'exact')
    i0 = sm.motor_current(platform, f0.axial_force_n, np.zeros(6), np.zeros(6)).current_a
    t = (np.arange(steps) * dt_s)[:, None]
    amp = np.array([0.30, -0.25, 0.20, -0.30, 0.25, -0.20])
    freq = np.array([1.0, 1.5, 2.0, 2.5, 1.2, 1.8])
    phase = 0.7 * np.arange(6)
    return i0 + amp * np.sin(2.0 * np.pi * freq * t + phase) * np.minimum(1.0, t / 0.1)


def _pose_errors(P: np.ndarray, Q: np.ndarray) -> Dict[str, float]:
    """Max position error [m] and rotation-error angle [rad] over two pose histories."""
    pos = float(np.linalg.norm(P[:, :3] - Q[:, :3], axis=1).max())
    Ra, Rb = rotation_matrix(P[:, 3:6]), rotation_matrix(Q[:, 3:6])
    ang = max(mm.rotation_error_rad(a, b) for a, b in zip(Ra, Rb))
    return {'pos_m': pos, 'rot_rad': float(ang)}


def _ours(platform: sm.Platform, currents: np.ndarray) -> np.ndarray:
    plant = PlantModel(platform)
    out = [plant.state_vector[:6]]
    for c in currents:
        plant.step(c)
        out.append(plant.state_vector[:6])
    return np.array(out)


def _dop853(platform: sm.Platform, currents: np.ndarray, dt_s: float) -> np.ndarray:
    """The reference: DOP853 on the numpy path's derivative (separate from the compiled
    step's glue)."""
    from scipy.integrate import solve_ivp
    x = np.zeros(12)
    out = [x[:6]]
    for c in currents:
        r = solve_ivp(lambda _t, xx, c=c: plant_state_derivative(platform, xx, c), (0.0, dt_s),
                      x, method='DOP853', rtol=1e-10, atol=1e-12)
        x = r.y[:, -1]
        out.append(x[:6])
    return np.array(out)


def _mujoco(platform: sm.Platform, currents: np.ndarray, dt_s: float, h_s: float,
            **kwargs) -> tuple[np.ndarray, float, float, float]:
    """Pose history at every ``dt_s``, max constraint violation [m], min/max leg length."""
    sim = mm.MujocoStewart.build(platform, dt_s=h_s, **kwargs)
    sim.reset()
    n = int(round(dt_s / h_s))
    out = [sim.pose()]
    viol, lmin, lmax = 0.0, math.inf, -math.inf
    for c in currents:
        for _ in range(n):
            sim.step(c)
        out.append(sim.pose())
        viol = max(viol, sim.constraint_violation_m())
        lengths = sim.lengths_m()
        lmin, lmax = min(lmin, lengths.min()), max(lmax, lengths.max())
    return np.array(out), viol, float(lmin), float(lmax)


def accuracy(platform: Optional[sm.Platform] = None, *, steps: int = 1000, dt_s: float = 1e-3,
             variants: Sequence[str] = mm.VARIANTS,
             integrators: Sequence[str] = ('RK4', 'Euler', 'implicitfast'),
             mujoco_ref_dt_s: float = 1e-5, friction_check: bool = True) -> dict:
    """Open-loop accuracy over ``steps * dt_s`` (see the module docstring)."""
    plat = platform or sm.default_platform()
    flat = frictionless(plat)
    cur = current_history(flat, steps, dt_s)
    res: dict = {'duration_s': steps * dt_s, 'dt_s': dt_s, 'mujoco_ref_dt_s': mujoco_ref_dt_s}
    ref = _dop853(flat, cur, dt_s)
    ours = _ours(flat, cur)
    res['motion_max_abs'] = {'pos_m': float(np.abs(ref[:, :3]).max()),
                             'rot_rad': float(np.abs(ref[:, 3:]).max())}
    res['ours_rk4_vs_dop853'] = _pose_errors(ours, ref)
    if friction_check:
        cur_f = current_history(plat, steps, dt_s)
        res['ours_rk4_vs_dop853_friction_on'] = _pose_errors(_ours(plat, cur_f),
                                                             _dop853(plat, cur_f, dt_s))
    for variant in variants:
        mref, viol, lmin, lmax = _mujoco(flat, cur, dt_s, mujoco_ref_dt_s, variant=variant)
        res[f'mujoco_{variant}_ref'] = dict(_pose_errors(mref, ref), constraint_violation_m=viol,
                                            length_min_m=lmin, length_max_m=lmax)
        for integ in integrators:
            P, viol, _, _ = _mujoco(flat, cur, dt_s, dt_s, variant=variant, integrator=integ)
            res[f'mujoco_{variant}_{integ}'] = {
                'vs_dop853': _pose_errors(P, ref), 'vs_mujoco_ref': _pose_errors(P, mref),
                'constraint_violation_m': viol}
    return res


def _stats_us(samples: List[float]) -> Stats:
    a = np.asarray(samples) / 1e3
    return {'median_us': float(np.median(a)), 'p99_us': float(np.percentile(a, 99)),
            'mean_us': float(a.mean()), 'n': int(a.size)}


class _Runner:
    """One simulator stepping along a cyclic current history; resets are not timed."""

    def __init__(self, step: Callable[[np.ndarray], None], reset: Callable[[], None],
                 currents: np.ndarray) -> None:
        self.step, self.reset, self.currents = step, reset, currents
        self.k = 0
        self.samples: List[float] = []

    def run(self, n: int, record: bool = True) -> None:
        clock = time.perf_counter_ns
        step, cur, out = self.step, self.currents, self.samples
        for _ in range(n):
            if self.k == len(cur):
                self.reset()
                self.k = 0
            c = cur[self.k]
            t0 = clock()
            step(c)
            t1 = clock()
            if record:
                out.append(t1 - t0)
            self.k += 1


def _mujoco_runner(platform: sm.Platform, currents: np.ndarray, **kwargs) -> _Runner:
    import mujoco
    sim = mm.MujocoStewart.build(platform, **kwargs)
    sim.reset()
    m, d, mj_step = sim.model, sim.data, mujoco.mj_step
    ctrl = d.ctrl

    def step(c: np.ndarray) -> None:
        ctrl[:] = c
        mj_step(m, d)
    return _Runner(step, sim.reset, currents)


def _plant_runner(platform: sm.Platform, currents: np.ndarray) -> _Runner:
    plant = PlantModel(platform)
    return _Runner(plant.step, lambda: plant.reset(np.zeros(6)), currents)


def timing(platform: Optional[sm.Platform] = None, *, steps: int = 10_000, block: int = 20,
           warmup: int = 200, dt_s: float = 1e-3) -> Dict[str, Stats]:
    """Per-step wall time of each simulator, alternating blocks of ``block`` steps."""
    plat = platform or sm.default_platform()
    flat = frictionless(plat)
    cur_on, cur_off = current_history(plat, 1000, dt_s), current_history(flat, 1000, dt_s)
    runners = {
        'plant_step_friction_on': _plant_runner(plat, cur_on),
        'plant_step_friction_off': _plant_runner(flat, cur_off),
        'mujoco_rk4_ujoint': _mujoco_runner(flat, cur_off, dt_s=dt_s, integrator='RK4'),
        'mujoco_rk4_spherical': _mujoco_runner(flat, cur_off, dt_s=dt_s, integrator='RK4',
                                               variant='spherical'),
        'mujoco_rk4_ujoint_frictionloss': _mujoco_runner(plat, cur_on, dt_s=dt_s,
                                                         integrator='RK4', friction=True),
        'mujoco_euler_ujoint': _mujoco_runner(flat, cur_off, dt_s=dt_s, integrator='Euler'),
        'mujoco_implicitfast_ujoint': _mujoco_runner(flat, cur_off, dt_s=dt_s,
                                                     integrator='implicitfast'),
    }
    for r in runners.values():
        r.run(warmup, record=False)
    done = 0
    while done < steps:
        n = min(block, steps - done)
        for r in runners.values():
            r.run(n)
        done += n
    return {k: _stats_us(r.samples) for k, r in runners.items()}


def _machine() -> dict:
    cpu = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    import mujoco
    import numba
    return {'node': _host.node(), 'machine': _host.machine(), 'cpu': cpu,
            'cpus': os.cpu_count(), 'python': _host.python_version(),
            'numpy': np.__version__, 'numba': numba.__version__, 'mujoco': mujoco.__version__}


def measure(platform: Optional[sm.Platform] = None, *, steps: int = 10_000, block: int = 20,
            with_accuracy: bool = True, accuracy_steps: int = 1000) -> dict:
    """Run the benchmark; a flat dict of the headline figures plus ``timing``/``accuracy``.

    Keys: ``plant_step_us`` (friction on), ``plant_step_friction_off_us``,
    ``mujoco_rk4_step_us`` (ujoint variant, friction off) and their ``*_p99_us``;
    ``ratio_plant_over_mujoco_rk4`` (goal <= ``GOAL_RATIO``); accuracy figures
    ``*_pos_err_m`` / ``*_rot_err_rad`` over 1 s; ``load_average`` (1, 5, 15 min, before and
    after), ``date``, ``machine``.
    """
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    tim = timing(platform, steps=steps, block=block)
    out: dict = {'date': datetime.datetime.now().astimezone().isoformat(timespec='seconds'),
                 'machine': _machine(), 'goal_ratio': GOAL_RATIO, 'block_steps': block}
    out['plant_step_us'] = tim['plant_step_friction_on']['median_us']
    out['plant_step_p99_us'] = tim['plant_step_friction_on']['p99_us']
    out['plant_step_friction_off_us'] = tim['plant_step_friction_off']['median_us']
    out['plant_step_friction_off_p99_us'] = tim['plant_step_friction_off']['p99_us']
    out['mujoco_rk4_step_us'] = tim['mujoco_rk4_ujoint']['median_us']
    out['mujoco_rk4_step_p99_us'] = tim['mujoco_rk4_ujoint']['p99_us']
    out['ratio_plant_over_mujoco_rk4'] = out['plant_step_us'] / out['mujoco_rk4_step_us']
    out['ratio_plant_friction_off_over_mujoco_rk4'] = (out['plant_step_friction_off_us']
                                                       / out['mujoco_rk4_step_us'])
    out['timing'] = tim
    if with_accuracy:
        acc = accuracy(platform, steps=accuracy_steps)
        out['accuracy'] = acc
        out['plant_pos_err_m'] = acc['ours_rk4_vs_dop853']['pos_m']
        out['plant_rot_err_rad'] = acc['ours_rk4_vs_dop853']['rot_rad']
        out['mujoco_rk4_pos_err_m'] = acc['mujoco_ujoint_RK4']['vs_dop853']['pos_m']
        out['mujoco_rk4_rot_err_rad'] = acc['mujoco_ujoint_RK4']['vs_dop853']['rot_rad']
        out['mujoco_rk4_constraint_violation_m'] = (
            acc['mujoco_ujoint_RK4']['constraint_violation_m'])
    out['wall_s'] = time.perf_counter() - t0
    out['load_average'] = {'before': list(load_before), 'after': list(os.getloadavg())}
    return out


def _print(res: dict) -> None:
    print(f'{res["date"]}  {res["machine"]["cpu"]} ({res["machine"]["cpus"]} cpus), '
          f'mujoco {res["machine"]["mujoco"]}, load average before '
          f'{", ".join(f"{x:.2f}" for x in res["load_average"]["before"])}, after '
          f'{", ".join(f"{x:.2f}" for x in res["load_average"]["after"])}')
    print(f'\nPer 1 ms step (blocks of {res["block_steps"]} steps, taking turns)')
    print(f'  {"simulator":40s} {"median us":>10s} {"p99 us":>10s} {"mean us":>10s}')
    for k, s in res['timing'].items():
        print(f'  {k:40s} {s["median_us"]:10.1f} {s["p99_us"]:10.1f} {s["mean_us"]:10.1f}')
    print(f'  ours (friction on) / MuJoCo RK4: {res["ratio_plant_over_mujoco_rk4"]:.2f}  '
          f'(friction off: {res["ratio_plant_friction_off_over_mujoco_rk4"]:.2f}; '
          f'goal <= {res["goal_ratio"]})')
    acc = res.get('accuracy')
    if not acc:
        return
    print(f'\nOpen loop, friction off, {acc["duration_s"]:g} s, same current history '
          f'(motion up to {acc["motion_max_abs"]["pos_m"] * 1e3:.1f} mm, '
          f'{math.degrees(acc["motion_max_abs"]["rot_rad"]):.2f} deg); max pose error')
    print(f'  {"trajectory":34s} {"vs DOP853 (ours) m":>20s} {"rad":>10s} '
          f'{"vs MuJoCo 10us m":>18s} {"rad":>10s} {"constraint m":>13s}')

    def row(name: str, a: dict, b: Optional[dict] = None, v: Optional[float] = None) -> None:
        s = f'  {name:34s} {a["pos_m"]:20.3g} {a["rot_rad"]:10.3g}'
        s += f' {b["pos_m"]:18.3g} {b["rot_rad"]:10.3g}' if b else f' {"":18s} {"":10s}'
        s += f' {v:13.3g}' if v is not None else ''
        print(s)
    row('ours RK4 1 ms (compiled)', acc['ours_rk4_vs_dop853'])
    if 'ours_rk4_vs_dop853_friction_on' in acc:
        row('ours RK4 1 ms, friction on *', acc['ours_rk4_vs_dop853_friction_on'])
    for key, val in acc.items():
        if not (key.startswith('mujoco_') and isinstance(val, dict)):
            continue
        if key.endswith('_ref'):
            row(f'{key[7:-4]} MuJoCo RK4 10 us (its ref)', val, None,
                val['constraint_violation_m'])
        else:
            _, variant, integ = key.split('_', 2)
            row(f'{variant} MuJoCo {integ} 1 ms', val['vs_dop853'], val['vs_mujoco_ref'],
                val['constraint_violation_m'])
    if 'ours_rk4_vs_dop853_friction_on' in acc:
        print('  * against DOP853 on our model with friction on (MuJoCo has no equivalent)')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=10_000, help='timed steps per simulator')
    parser.add_argument('--block', type=int, default=20, help='steps per turn')
    parser.add_argument('--no-accuracy', action='store_true', help='timing only')
    parser.add_argument('--json', help='write the results here')
    args = parser.parse_args()
    res = measure(steps=args.steps, block=args.block, with_accuracy=not args.no_accuracy)
    _print(res)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + '\n')
        print(f'\nwritten {args.json}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
