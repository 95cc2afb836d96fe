"""The offline closed loop (stewart_sim.engines.offline) against the Python loop of the same cores.

``run_offline`` steps the controller's and the plant core's compiled steps in one compiled
call per block; a Python loop of ``Controller.step_arrays`` and ``PlantCore.step`` is the
reference. Held bit for bit: every state, applied current and reading, the events, and the
objects left behind (so the two can be mixed), on the nominal platform and on an as-built
one with encoder offsets, coupling compensation, monitor steps and demands the controller
rejects.
"""
from __future__ import annotations

import numpy as np
import pytest

from stewart_control.controller import Controller, ControllerConfig
from stewart_model import build_platform, default_params_path, load_params
from stewart_model.asbuilt import with_measured_joints
from stewart_sim.engines.offline import run_offline
from stewart_sim.plant.core import PlantCore, SafetyConfig, SensorConfig
from stewart_sim.trajectory.profiles import make_profile

PARAMS = load_params(default_params_path())
NOMINAL = build_platform(PARAMS)


def demands(profile: str, steps: int, k0: int = 0):
    t = (k0 + np.arange(steps)) * 1e-3
    return tuple(np.ascontiguousarray(a) for a in make_profile(profile).sample(t))


def python_loop(plant, controller, P, V, A, monitor_every=0):
    """Step the reference: what bench_loop and a user's loop over the cores do."""
    x, applied, readings, events = [], [], [], []
    for i in range(P.shape[0]):
        k = plant.step_index
        m = plant.measurement
        monitor = monitor_every > 0 and k % monitor_every == 0
        out = controller.step_arrays(k * plant.dt_s, P[i], V[i], A[i], m.length_m,
                                     m.velocity_m_s, m.force_n, monitor=monitor)
        if out.events:
            events.append((i, tuple(out.events)))
        m = plant.step(out.total_a)
        x.append(plant.model.state_vector)
        applied.append(plant.applied_currents_a)
        readings.append((m.length_m, m.velocity_m_s, m.force_n))
    return np.array(x), np.array(applied), np.array(readings), events


def assert_same_objects(pa, ca, pb, cb):
    assert pa.step_index == pb.step_index
    assert pa.model.current_time_s == pb.model.current_time_s
    assert pa.model.state_vector.tobytes() == pb.model.state_vector.tobytes()
    assert pa.model.output_array().tobytes() == pb.model.output_array().tobytes()
    for name in ('length_m', 'velocity_m_s', 'force_n'):
        assert getattr(pa.measurement, name).tobytes() == getattr(pb.measurement, name).tobytes()
    assert pa.measurement.time_s == pb.measurement.time_s
    assert pa.applied_currents_a.tobytes() == pb.applied_currents_a.tobytes()
    for name in ('state', 'output', 'scratch'):        # the controllers' records, bit for bit
        assert getattr(ca.kernel, name).tobytes() == getattr(cb.kernel, name).tobytes(), name


@pytest.mark.parametrize('model', ['enhanced', 'exact'])
def test_offline_loop_equals_the_python_loop_bit_for_bit(model: str) -> None:
    P, V, A = demands('roll_13deg', 1500)
    config = ControllerConfig.from_params(PARAMS, feedforward_model=model)
    pa, ca = PlantCore(NOMINAL), Controller(NOMINAL, config)
    pb, cb = PlantCore(NOMINAL), Controller(NOMINAL, config)
    x, applied, readings, events = python_loop(pa, ca, P, V, A)
    run = run_offline(pb, cb, P, V, A)
    assert run.state.tobytes() == x.tobytes()
    assert run.applied_a.tobytes() == applied.tobytes()
    assert run.readings.tobytes() == readings.tobytes()
    assert run.events == events == []
    assert run.time_s[-1] == pb.model.current_time_s
    assert_same_objects(pa, ca, pb, cb)
    # ... and the two can be mixed: Python steps after an offline block, and back.
    P2, V2, A2 = demands('roll_13deg', 300, k0=1500)
    python_loop(pa, ca, P2, V2, A2)
    python_loop(pb, cb, P2[:100], V2[:100], A2[:100])
    run_offline(pb, cb, P2[100:], V2[100:], A2[100:])
    assert_same_objects(pa, ca, pb, cb)


def test_as_built_compensated_monitored_with_rejected_demands() -> None:
    """Encoder offsets, compensation, monitor steps; demands rejected on the way (events)."""
    offsets = np.array([2e-4, -1e-4, 5e-5, 0.0, -3e-4, 1e-4])
    params = with_measured_joints(PARAMS, NOMINAL.base_joints_world,
                                  NOMINAL.top_joints_platform + 5e-4, encoder_offsets_m=offsets)
    plant_platform = build_platform(params)
    # The controller knows the offsets nearly (a calibration): it corrects the readings.
    ctrl_platform = build_platform(with_measured_joints(
        PARAMS, NOMINAL.base_joints_world, NOMINAL.top_joints_platform,
        encoder_offsets_m=0.9 * offsets))
    config = ControllerConfig.from_params(PARAMS, coupling_compensation=True)
    P, V, A = demands('heave_300mm', 1200)
    P[400:430, 2] += 5.0                   # beyond the stroke: rejected, the last one held
    P[700, 3] = np.nan                     # malformed
    runs = []
    for offline in (False, True):
        plant = PlantCore(plant_platform, sensor=SensorConfig(encoder_counts_per_rev=131072))
        ctrl = Controller(ctrl_platform, config)
        assert ctrl.kernel.config['has_encoder_offsets'][0]
        if offline:
            run = run_offline(plant, ctrl, P, V, A, monitor_every=7)
            runs.append((run.state, run.applied_a, run.readings, run.events, plant, ctrl))
        else:
            runs.append((*python_loop(plant, ctrl, P, V, A, monitor_every=7), plant, ctrl))
    (xa, ia, ra, ea, pa, ca), (xb, ib, rb, eb, pb, cb) = runs
    assert xa.tobytes() == xb.tobytes() and ia.tobytes() == ib.tobytes()
    assert ra.tobytes() == rb.tobytes()
    assert ea == eb and len(ea) >= 3       # rejected, valid again, malformed, ...
    assert any('holding the last valid demand' in t for _, texts in ea for t in texts)
    assert_same_objects(pa, ca, pb, cb)


def test_a_command_the_plant_rejects_raises_its_message_after_identical_steps() -> None:
    P, V, A = demands('heave_300mm', 400)
    safety = SafetyConfig(max_command_current_a=1.0)  # below what holding the platform takes
    pa, ca = PlantCore(NOMINAL, safety=safety), Controller(NOMINAL,
                                                          ControllerConfig.from_params(PARAMS))
    pb, cb = PlantCore(NOMINAL, safety=safety), Controller(NOMINAL,
                                                          ControllerConfig.from_params(PARAMS))
    with pytest.raises(ValueError) as python_error:
        python_loop(pa, ca, P, V, A)
    with pytest.raises(ValueError) as offline_error:
        run_offline(pb, cb, P, V, A)
    assert str(offline_error.value) == str(python_error.value)
    assert 'beyond the accepted' in str(offline_error.value)
    assert_same_objects(pa, ca, pb, cb)


@pytest.mark.parametrize('case', ['noise', 'shape', 'monitor'])
def test_what_it_cannot_run_compiled_it_refuses(case: str) -> None:
    P, V, A = demands('heave_300mm', 10)
    plant, ctrl = PlantCore(NOMINAL), Controller(NOMINAL, ControllerConfig.from_params(PARAMS))
    kwargs = {}
    if case == 'noise':
        plant = PlantCore(NOMINAL, sensor=SensorConfig(length_noise_m=1e-6))
        words = 'sensor noise'
    elif case == 'shape':
        P = P[:, :5]
        words = r'\(N, 6\)'
    else:
        kwargs = {'monitor_every': -1}
        words = 'monitor_every'
    with pytest.raises(ValueError, match=words):
        run_offline(plant, ctrl, P, V, A, **kwargs)
    assert plant.step_index == 0


_ALLOCATIONS_SCRIPT = r'''
import json, sys
import numpy as np
from numba.core.runtime import rtsys
from stewart_control.controller import Controller, ControllerConfig
from stewart_model import build_platform, default_params_path, load_params
from stewart_sim.engines.offline import run_offline
from stewart_sim.plant.core import PlantCore
from stewart_sim.trajectory.profiles import make_profile

platform = build_platform(load_params(default_params_path()))
profile = make_profile(sys.argv[1])
plant, ctrl = PlantCore(platform), Controller(platform, ControllerConfig.from_params(
    platform.params, feedforward_model=sys.argv[2]))
counts, k = [], 0
for n in (10, 10, 1010):        # the first block loads the code; then a short and a long one
    P, V, A = (np.ascontiguousarray(a) for a in profile.sample((k + np.arange(n)) * 1e-3))
    before = rtsys.get_allocation_stats().alloc
    run = run_offline(plant, ctrl, P, V, A, monitor_every=100)
    counts.append(rtsys.get_allocation_stats().alloc - before)
    assert not run.events, run.events
    k += n
print(json.dumps(counts))
'''


@pytest.mark.parametrize('model', ['rigid', 'enhanced'])
def test_compiled_loop_allocates_nothing_per_step(model, tmp_path):
    """Check that the compiled controller and plant steps allocate no memory per step.

    numba's runtime counts its allocations (``NUMBA_NRT_STATS=1``, set before numba loads,
    hence a subprocess): a block of 1010 steps must allocate exactly what a block of 10 does
    (the block's own scratch), monitor steps included. The scratch the 1 kHz path needs
    (forward kinematics, feedforward groups and solves) is owned by the controller and the
    plant core.
    """
    import json
    import os
    import subprocess
    import sys
    script = tmp_path / 'allocations.py'
    script.write_text(_ALLOCATIONS_SCRIPT)
    env = dict(os.environ, NUMBA_NRT_STATS='1')
    done = subprocess.run([sys.executable, str(script), 'roll_13deg', model], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    first, short, long = json.loads(done.stdout.strip().splitlines()[-1])
    assert long == short, (f'{model}: {long} allocations in 1010 steps, {short} in 10: '
                           f'{(long - short) / 1000:g} per step')
