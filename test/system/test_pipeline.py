"""The whole suite on DDS: plant, controller and trajectory as three processes, in lockstep.

`stewart-sim run` is started the way `ros2 run stewart_sim stewart-sim` would start it. A short
heave (same shape as heave_300mm, faster) keeps the test under a minute per run; the full
paper scenarios are checked against the reference bags in test_reference_bags.py.
"""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from stewart_sim.bags import bag_topics, compare_bags_exact
from stewart_sim.engines.procs import resolve_executable

SHORT_HEAVE = ['--set', 'trajectory.rise_s=1.2', '--set', 'trajectory.hold_s=0.2',
               '--set', 'trajectory.final_hold_s=0.2', '--set', 'trajectory.start_delay_s=0.1']


def run_cli(args: list[str], env: dict[str, str], timeout_s: float = 600) -> str:
    exe = resolve_executable('stewart_sim', 'stewart-sim')
    out = subprocess.run([str(exe), *args], env=env, capture_output=True, text=True,
                         timeout=timeout_s)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out.stdout


@pytest.fixture(scope='module')
def short_runs(tmp_path_factory) -> list[Path]:
    from stewart_sim.engines.procs import ros_environment

    env = ros_environment()  # the session's domain, loopback only (test/conftest.py)
    root = tmp_path_factory.mktemp('pipeline')
    folders = []
    for k in range(2):
        folder = root / f'run{k}'
        run_cli(['run', 'heave_300mm', '--out', str(folder), *SHORT_HEAVE], env)
        folders.append(folder)
    return folders


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(1200)  # includes the two runs of the module fixture
def test_heave_is_tracked_through_three_processes(short_runs) -> None:
    folder = short_runs[0]
    metrics = json.loads((folder / 'metrics.json').read_text())
    assert metrics['main_dof'] == 'z' and metrics['demanded_dofs'] == ['z']
    assert metrics['amplitudes']['z']['value'] == pytest.approx(0.30, abs=1e-9)
    assert metrics['tracking']['z']['max_abs_error'] < 1e-3  # < 1 mm of a 300 mm heave
    assert metrics['watchdog']['trips'] == 0
    assert metrics['saturation']['events'] == 0
    # Feedforward dominates the feedback (the paper's third conclusion) with 'enhanced'.
    legs = metrics['legs'].values()
    assert all(leg['feedback_rms_a'] < 0.2 * leg['feedforward_rms_a'] for leg in legs)
    # Every step is in the bag, one command per plant step, up to the defined end time.
    n = metrics['samples']
    assert n['currents'] == n['leg_state'] == 3401       # steps 0..3400 (2.9 s + 0.5 s settle)
    assert {'/platform/demand', '/platform/true_motion', '/legs/currents', '/legs/state',
            '/joint_states', '/plant/status'} <= set(bag_topics(folder / 'bag'))
    assert len(list(folder.glob('fig_*.png'))) == 4


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(1200)  # includes the two runs of the module fixture
def test_lockstep_runs_are_bit_identical(short_runs) -> None:
    """Two runs of one scenario: the same bag, every message of every recorded topic.

    Statuses included (in lockstep they are functions of simulated time too), same count,
    same bytes.
    """
    diff = compare_bags_exact(short_runs[0] / 'bag', short_runs[1] / 'bag')
    assert diff.identical, diff
    assert len(diff.topics) == 10
