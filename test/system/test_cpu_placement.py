"""Where a run's nodes run: a lockstep run over DDS puts the plant and the controller on one CPU.

Their steps alternate; a hand-over on one CPU wakes no other (stewart_ros.cpus). The nodes'
logs of a DDS run are checked by test_engines; here the placement rule of the run description.
"""
from __future__ import annotations

import pytest

from stewart_sim.engines import scenario as S

NODES = ('plant', 'controller', 'trajectory', 'recorder')


@pytest.mark.parametrize('cpus, loop, rest', [([0, 1], [1], [0]), ([0, 1, 2, 3], [3], [0, 1, 2]),
                                              ([2, 5], [5], [2])])
def test_the_loop_shares_the_last_cpu_the_others_take_the_rest(cpus, loop, rest) -> None:
    sections: dict = {n: {} for n in NODES}
    S.place_on_cpus(sections, cpus)
    assert [sections[n]['cpu_affinity'] for n in NODES] == [loop, loop, rest, rest]


def test_one_cpu_pins_nothing_and_a_users_choice_stands() -> None:
    sections: dict = {n: {} for n in NODES}
    S.place_on_cpus(sections, [0])
    assert all('cpu_affinity' not in s for s in sections.values())
    sections = {n: {} for n in NODES}
    sections['trajectory']['cpu_affinity'] = []
    S.place_on_cpus(sections, [0, 1])
    assert sections['trajectory']['cpu_affinity'] == []
    assert sections['plant']['cpu_affinity'] == [1]


def test_only_lockstep_runs_over_dds_are_placed(monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.setattr('stewart_ros.cpus.allowed_cpus', lambda: [0, 1])
    dds = S.build_run_spec('heave_300mm')
    assert dds.sections['plant']['cpu_affinity'] == dds.sections['controller']['cpu_affinity']
    user = S.build_run_spec('heave_300mm', overrides=['plant.cpu_affinity=[0]'])
    assert user.sections['plant']['cpu_affinity'] == [0]
    for spec in (S.build_run_spec('heave_300mm', engine='inprocess'),
                 S.build_run_spec('heave_300mm', realtime=True)):
        assert all('cpu_affinity' not in spec.sections[n] for n in NODES)
