"""Short in-process runs for the study tests (the paper's heave, shortened to 3.4 s)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

#: The heave_300mm scenario in 3.4 simulated seconds: what the engine tests use too.
SHORT = ('trajectory.rise_s=1.2', 'trajectory.hold_s=0.2', 'trajectory.final_hold_s=0.2',
         'trajectory.start_delay_s=0.1')

#: The model's excitation (stewart_model.calibration.EXCITATION_SINES) three times faster:
#: 60 s of calibration data in 20 s, for the calibration and study tests.
FAST_EXCITATION_PERIOD_S = 20.0
FAST_EXCITATION = (
    'trajectory.profile=sine', 'trajectory.components_dof=[x,y,z,roll,pitch,yaw]',
    f'trajectory.components_amplitude=[0.3,0.08,0.06,{math.radians(6)!r},'
    f'{math.radians(5.5)!r},{math.radians(8)!r}]',
    'trajectory.components_frequency_hz='
    f'{[c / FAST_EXCITATION_PERIOD_S for c in (4, 5, 3, 7, 8, 6)]!r}',
    'trajectory.components_phase_rad=[0.0,1.13,0.6,2.41,0.29,2.56]',
    'trajectory.components_offset=[0.0,0.0,0.05,0.0,0.0,0.0]', 'trajectory.cycles=3.0',
    'trajectory.ramp_cycles=0.25', 'trajectory.start_delay_s=0.1',
    'trajectory.final_hold_s=0.1')


def run_short(bag: Path | None, overrides: Sequence[str] = (), scenario: str = 'heave_300mm',
              short: Sequence[str] = SHORT, **options):  # noqa: ANN003, ANN201
    """Run ``scenario`` in-process with the short profile; return the InProcessResult."""
    from stewart_sim.engines.inprocess import run_inprocess
    from stewart_sim.engines.scenario import build_run_spec

    spec = build_run_spec(scenario, engine='inprocess', overrides=[*short, *overrides],
                          **options)
    return run_inprocess(spec, bag)


def set_args(overrides: Sequence[str]) -> list[str]:
    """``--set`` arguments of ``stewart-sim`` for ``overrides``."""
    out: list[str] = []
    for item in overrides:
        out += ['--set', item]
    return out
