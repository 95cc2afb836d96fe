"""Short in-process runs for the study tests (the paper's heave, shortened to 3.4 s)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

#: The heave_300mm scenario in 3.4 simulated seconds: what the engine tests use too.
SHORT = ('trajectory.rise_s=1.2', 'trajectory.hold_s=0.2', 'trajectory.final_hold_s=0.2',
         'trajectory.start_delay_s=0.1')


def run_short(bag: Path | None, overrides: Sequence[str] = (), scenario: str = 'heave_300mm',
              short: Sequence[str] = SHORT, **options):  # noqa: ANN003, ANN201
    """Run ``scenario`` in-process with the short profile; return the InProcessResult."""
    from stewart_sim.engine_inprocess import run_inprocess
    from stewart_sim.scenario import build_run_spec

    spec = build_run_spec(scenario, engine='inprocess', overrides=[*short, *overrides],
                          **options)
    return run_inprocess(spec, bag)


def set_args(overrides: Sequence[str]) -> list[str]:
    """``--set`` arguments of ``stewart-sim`` for ``overrides``."""
    out: list[str] = []
    for item in overrides:
        out += ['--set', item]
    return out
