"""Offline closed loop (no DDS): plant core + controller + trajectory in one process.

Reports µs per 1 ms step for each part — the plant core (``PlantCore.step``: RK4, outputs,
sensors, command check), the controller (``Controller.step_arrays``, the allocation-free fast
path) and the trajectory sampling (``Profile.sample``: by default the demands of each block
in one vectorised call, bit-identical to one call per step, which ``--trajectory per-step``
measures, as the trajectory node samples each tick) — their sum and the real-time factor
(simulated seconds per wall second). Nothing is asserted.

Side by side with older code in the same run (the machine's load then affects both alike):
``--compare-controller DIR`` (a directory holding an older ``controller.py`` and ``pid.py``,
imported as the package ``stewart_control_ref`` and driven through its ``step()`` with
``Demand``/``LegMeasurement`` objects, as this bench did before) and ``--compare-plant-core
FILE`` (an older ``plant_core.py``). Each version runs its own loop; the loops take turns in
blocks of ``--block`` steps.

Run: ``source tools/env.sh && python bench/bench_loop.py [--steps 5000] [--model enhanced]
[--profile roll_13deg] [--compare-controller /tmp/ref --compare-plant-core /tmp/ref/pc.py]``.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from types import ModuleType
from typing import Dict, Optional

import numpy as np

from stewart_control.controller import Controller, ControllerConfig
from stewart_model import default_platform
from stewart_sim.plant import core as plant_core
from stewart_sim.trajectory.profiles import make_profile


def _load_module(path: str, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _load_package(directory: str, name: str) -> ModuleType:
    """``directory`` (with controller.py, pid.py) as package ``name``; returns its controller."""
    package = ModuleType(name)
    package.__path__ = [str(directory)]
    sys.modules[name] = package
    return importlib.import_module(f'{name}.controller')


class Loop:
    """One closed loop that can be advanced block by block, timing each part."""

    def __init__(self, label: str, platform, profile, model: str, core_module: ModuleType,
                 controller_module: Optional[ModuleType], monitor_every: int,
                 batch_trajectory: bool) -> None:
        self.label = label
        self.batch_trajectory = batch_trajectory
        self.plant = core_module.PlantCore(platform)
        self.profile = profile
        self.dt_s = self.plant.dt_s
        self.monitor_every = monitor_every
        if controller_module is None:             # this tree: the fast path
            self.ctrl = Controller(platform, ControllerConfig.from_params(
                platform.params, feedforward_model=model))
            self.old = None
        else:                                      # an older controller: its step()
            self.old = controller_module
            self.ctrl = controller_module.Controller(
                platform, controller_module.ControllerConfig.from_params(
                    platform.params, feedforward_model=model))
        self.k = 0
        self.t = {'trajectory': 0.0, 'controller': 0.0, 'plant': 0.0}

    def run(self, steps: int) -> None:
        clock = time.perf_counter
        plant, ctrl, profile, old = self.plant, self.ctrl, self.profile, self.old
        t_traj = t_ctrl = t_plant = 0.0
        if self.batch_trajectory:                  # the block's demands in one call
            t0 = clock()
            block = profile.sample((self.k + np.arange(steps)) * self.dt_s)
            t_traj += clock() - t0
        for i in range(steps):
            t = self.k * self.dt_s
            t0 = clock()
            if self.batch_trajectory:
                pose, twist, accel = block[0][i], block[1][i], block[2][i]
            else:
                pose, twist, accel = profile.sample(t)
            t1 = clock()
            m = plant.measurement
            if old is None:
                monitor = self.monitor_every > 0 and self.k % self.monitor_every == 0
                total = ctrl.step_arrays(t, pose, twist, accel, m.length_m, m.velocity_m_s,
                                         m.force_n, monitor=monitor).total_a
            else:
                total = np.asarray(ctrl.step(t, old.Demand(pose, twist, accel),
                                             old.LegMeasurement(m.length_m, m.velocity_m_s,
                                                                m.force_n)).total_a)
            t2 = clock()
            plant.step(total)
            t3 = clock()
            t_traj += t1 - t0
            t_ctrl += t2 - t1
            t_plant += t3 - t2
            self.k += 1
        self.t['trajectory'] += t_traj
        self.t['controller'] += t_ctrl
        self.t['plant'] += t_plant

    def report(self) -> Dict[str, float]:
        per = {k: v / self.k * 1e6 for k, v in self.t.items()}
        per['total'] = sum(per.values())
        per['rtf'] = 1e6 * self.dt_s / per['total']
        return per


class CompiledLoop:
    """The same closed loop through ``engines.offline.run_offline``, compiled per block.

    Parts: ``trajectory`` (the block's demands, one ``Profile.sample``) and ``loop`` (the
    controller's and the plant core's compiled steps of the block, bit for bit the Python
    loop's; test/plant/test_offline.py).
    """

    def __init__(self, label: str, platform, profile, model: str, monitor_every: int) -> None:
        from stewart_sim.engines.offline import run_offline
        self.label = label
        self._run_offline = run_offline
        self.plant = plant_core.PlantCore(platform)
        self.ctrl = Controller(platform, ControllerConfig.from_params(
            platform.params, feedforward_model=model))
        self.profile = profile
        self.dt_s = self.plant.dt_s
        self.monitor_every = monitor_every
        self.k = 0
        self.t = {'trajectory': 0.0, 'loop': 0.0}

    def run(self, steps: int) -> None:
        clock = time.perf_counter
        t0 = clock()
        pose, twist, accel = self.profile.sample((self.k + np.arange(steps)) * self.dt_s)
        t1 = clock()
        self._run_offline(self.plant, self.ctrl, pose, twist, accel, self.monitor_every)
        t2 = clock()
        self.t['trajectory'] += t1 - t0
        self.t['loop'] += t2 - t1
        self.k += steps

    def report(self) -> Dict[str, float]:
        per = {k: v / self.k * 1e6 for k, v in self.t.items()}
        per['total'] = sum(per.values())
        per['rtf'] = 1e6 * self.dt_s / per['total']
        return per


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=5000, help='1 ms steps per loop')
    parser.add_argument('--block', type=int, default=250, help='steps per turn when comparing')
    parser.add_argument('--model', default='enhanced', help='feedforward model')
    parser.add_argument('--profile', default='roll_13deg', help='trajectory profile')
    parser.add_argument('--monitor-every', type=int, default=0,
                        help='exact Jacobian condition of the estimate every N steps (what a '
                        'node publishing at monitor_rate_hz asks for); 0: never')
    parser.add_argument('--trajectory', choices=('batch', 'per-step'), default='batch',
                        help='"new" loop: sample the demands of each block in one vectorised '
                        'call (the same numbers) or one call per step ("ref" always per step)')
    parser.add_argument('--compare-controller', metavar='DIR',
                        help='older controller.py + pid.py, run side by side as "ref"')
    parser.add_argument('--compare-plant-core', metavar='FILE',
                        help='older plant_core.py for the "ref" loop')
    args = parser.parse_args()
    platform = default_platform()
    profile = make_profile(args.profile)

    batch = args.trajectory == 'batch'
    loops = [Loop('new', platform, profile, args.model, plant_core, None, args.monitor_every,
                  batch)]
    if args.compare_controller or args.compare_plant_core:
        ref_ctrl = (_load_package(args.compare_controller, 'stewart_control_ref')
                    if args.compare_controller else None)
        ref_core = (_load_module(args.compare_plant_core, 'plant_core_ref')
                    if args.compare_plant_core else plant_core)
        loops.append(Loop('ref', platform, profile, args.model, ref_core, ref_ctrl,
                          args.monitor_every, False))
    for loop in loops:                               # warm-up: first calls, caches
        loop.run(20)
        loop.k = 0
        loop.plant.reset()
        loop.ctrl.reset()
        loop.t = dict.fromkeys(loop.t, 0.0)

    load0 = os.getloadavg()
    done = 0
    while done < args.steps:
        n = min(args.block, args.steps - done)
        for loop in loops:
            loop.run(n)
        done += n
    load1 = os.getloadavg()

    dt = loops[0].dt_s
    print(f'{args.steps} steps of {dt * 1e3:g} ms per loop, profile {args.profile}, feedforward '
          f'{args.model}, monitor every {args.monitor_every or "never"}, trajectory '
          f'{args.trajectory} (new); load average '
          f'{load0[0]:.2f} -> {load1[0]:.2f} (1 min)')
    results = {loop.label: loop.report() for loop in loops}
    header = '  part                    ' + ''.join(f'{label:>12s}' for label in results)
    if len(results) == 2:
        header += '     ref/new'
    print(header + '   [us per step]')
    for part in ('plant', 'controller', 'trajectory', 'total'):
        line = f'  {part:22s}' + ''.join(f'{r[part]:12.1f}' for r in results.values())
        if len(results) == 2:
            line += f'{results["ref"][part] / results["new"][part]:11.1f}x'
        print(line)
    line = f'  {"real-time factor":22s}' + ''.join(f'{r["rtf"]:11.1f}x' for r in results.values())
    print(line + '   (goal 50x)')
    new = results['new']
    print(f'  controller share of the loop (new): {new["controller"] / new["total"]:.0%}; '
          f'with a free plant the loop would run at '
          f'{1e6 * dt / (new["controller"] + new["trajectory"]):.0f}x')
    for loop in loops:
        err = np.abs(loop.plant.outputs.pose - profile.sample(loop.k * dt)[0])
        print(f'  {loop.label}: |pose error| at the end {np.array2string(err, precision=2)}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
