"""Check whether the numbers of two copies of stewart_model are the same, bit for bit.

Runs both versions on the same inputs: every inverse-dynamics model (one sample and a batch),
the exact model's joint reactions and generalised forces, the plant's acceleration (batch),
30 RK4 steps on both plant backends, the feedforward of every model, the mechanical energy,
the motor current and the forward kinematics; prints, per output, ``identical`` or the
largest relative difference. Used for issue #12 to show that per-leg parameters left the
default platform's numbers unchanged.

Run: ``source tools/env.sh && python bench/compare_outputs.py /path/to/old/src/stewart_model/
stewart_model [params.yaml]`` (default: the installed default parameter file). Exit status 1
when any output differs. The other copy is imported as ``stewart_model_ref`` (as
``bench_model.py --compare`` does, so numba's cache in that tree serves both).
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Dict

import numpy as np


def _load(path: str, alias: str) -> ModuleType:
    init = Path(path) / '__init__.py'
    spec = importlib.util.spec_from_file_location(alias, init,
                                                  submodule_search_locations=[str(path)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[alias] = module
    spec.loader.exec_module(module)
    return module


def _outputs(pkg: ModuleType, params_file: str) -> Dict[str, np.ndarray]:
    dyn = sys.modules[pkg.__name__ + '.dynamics']
    plat = pkg.build_platform(pkg.load_params(params_file))
    rng = np.random.default_rng(5)
    n = 50
    pose = rng.uniform(-1, 1, (n, 6)) * [0.05, 0.05, 0.15, 0.12, 0.12, 0.12]
    twist = rng.uniform(-1, 1, (n, 6)) * [0.2, 0.2, 0.3, 0.4, 0.4, 0.4]
    accel = rng.uniform(-1, 1, (n, 6)) * [1, 1, 1, 2, 2, 2]
    cur = rng.uniform(-30, 30, (n, 6))
    out: Dict[str, np.ndarray] = {}
    for model in pkg.MODELS:
        fb = pkg.inverse_dynamics(plat, pose, twist, accel, model)
        out[f'inverse_dynamics {model}, batch'] = fb.axial_force_n
        out[f'inverse_dynamics {model}, one sample'] = np.array([
            pkg.inverse_dynamics(plat, pose[k], twist[k], accel[k], model).axial_force_n
            for k in range(10)])
        if model == 'exact':
            out['exact top-joint forces'] = fb.top_joint_force_on_platform_n
            out['exact base-joint forces'] = fb.base_joint_force_on_leg_n
    for model in pkg.FEEDFORWARD_MODELS:
        ff = [pkg.feedforward(plat, pose[k], twist[k], accel[k], model) for k in range(10)]
        out[f'feedforward {model}: current'] = np.array([x.current_a for x in ff])
        out[f'feedforward {model}: force'] = np.array([x.axial_force_n for x in ff])
    out['plant_acceleration, batch'] = pkg.plant_acceleration(plat, pose, twist, cur)['accel']
    for backend in ('compiled', 'python'):
        m = pkg.PlantModel(plat, pose=pose[0], config=pkg.PlantConfig(backend=backend))
        states = []
        for k in range(30):
            m.step(cur[k % n] * 0.3)
            states.append(m.state_vector)
        out[f'PlantModel {backend}: 30 steps'] = np.array(states)
        out[f'PlantModel {backend}: screw force'] = m.outputs().screw_force_n
    out['mechanical_energy'] = dyn.mechanical_energy(plat, pose, twist, True)
    out['motor_current'] = pkg.motor_current(plat, out['inverse_dynamics exact, batch'],
                                             twist, accel).current_a
    terms = dyn.exact_terms(plat, pose[:5], twist[:5])
    q_p, q_l, _ = dyn.exact_generalised_inertia_force(plat, terms, accel[:5, None, :])
    out['exact generalised inertia force'] = q_p + q_l
    lengths = pkg.inverse_kinematics(plat, 0.5 * pose).lengths_m
    out['forward_kinematics'] = pkg.forward_kinematics(plat, lengths).pose
    return out


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    import stewart_model
    ref = _load(sys.argv[1], 'stewart_model_ref')
    params_file = sys.argv[2] if len(sys.argv) > 2 else str(stewart_model.default_params_path())
    new, old = _outputs(stewart_model, params_file), _outputs(ref, params_file)
    differ = 0
    for key, a in new.items():
        b = old[key]
        if np.array_equal(a, b):
            print(f'{key:42s} identical')
        else:
            differ += 1
            rel = np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300)
            print(f'{key:42s} DIFFERS, max relative {rel:.3g}')
    print('all identical' if not differ else f'{differ} outputs differ')
    return 1 if differ else 0


if __name__ == '__main__':
    sys.exit(main())
