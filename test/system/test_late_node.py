"""Which node the orchestrator names when lockstep stalls (engine_dds._late_node), no processes."""
from __future__ import annotations

from types import SimpleNamespace

from stewart_interfaces.msg import LockstepReport

from stewart_sim.engines.dds import _LockstepProgress, _late_node, _startup_text


def _waits(node: str, peer: str, waited_s: float, what: str, step: int = 900) -> SimpleNamespace:
    return SimpleNamespace(node=node, peer=peer, waited_s=waited_s, waiting_for=what,
                           state=LockstepReport.STATE_WAITING, step=step)


def test_a_chain_ends_at_the_node_that_does_not_wait() -> None:
    reports = {'plant': _waits('plant', 'controller', 2.0, 'command of step 900'),
               'controller': _waits('controller', 'trajectory', 1.9, 'demand of step 900'),
               'trajectory': SimpleNamespace(node='trajectory', peer='', waited_s=0.0,
                                             waiting_for='', state=LockstepReport.STATE_RUNNING)}
    late, what, waited = _late_node(reports, {n: 10.0 for n in reports}, 10.1)
    assert (late, waited) == ('trajectory', 2.0)
    assert what == 'controller waits for demand of step 900'


def test_a_cycle_of_waits_names_the_member_heard_from_least_recently() -> None:
    """A cycle of waits names its member heard from least recently.

    A frozen trajectory's last report says it waits for the plant's clock: the waits form a
    cycle until that report goes stale; the frozen node is the one that stopped reporting.
    """
    reports = {'plant': _waits('plant', 'controller', 1.5, 'command of step 900'),
               'controller': _waits('controller', 'trajectory', 1.4, 'demand of step 900'),
               'trajectory': _waits('trajectory', 'plant', 0.01, 'clock tick 850')}
    seen = {'plant': 20.0, 'controller': 20.0, 'trajectory': 18.6}   # frozen 1.5 s ago
    late, what, _ = _late_node(reports, seen, 20.1)
    assert late == 'trajectory'
    assert what == 'controller waits for demand of step 900'
    # Frozen controller: the same cycle, the controller is the silent one.
    seen = {'plant': 20.0, 'controller': 18.6, 'trajectory': 20.0}
    assert _late_node(reports, seen, 20.1)[0] == 'controller'


def test_the_chain_follows_waits_still_below_the_stall_threshold() -> None:
    """Under load the plant's wait crosses stall_warning_s before the controller's does.

    The controller's shorter wait (still RUNNING) for the frozen trajectory is followed:
    the late node is the trajectory, not the controller.
    """
    controller = _waits('controller', 'trajectory', 1.8, 'demand of step 658')
    controller.state = LockstepReport.STATE_RUNNING
    reports = {'plant': _waits('plant', 'controller', 2.1, 'command of step 658'),
               'controller': controller}
    seen = {'plant': 30.0, 'controller': 30.0, 'trajectory': 27.5}
    late, what, waited = _late_node(reports, seen, 30.1)
    assert (late, waited) == ('trajectory', 2.1)
    assert what == 'controller waits for demand of step 658'
    # No wait above the threshold yet: no stall.
    reports['plant'].state = LockstepReport.STATE_RUNNING
    assert _late_node(reports, seen, 30.1) is None


def test_a_stale_report_is_the_late_node_itself() -> None:
    reports = {'plant': _waits('plant', 'controller', 5.0, 'command of step 10'),
               'controller': _waits('controller', 'plant', 0.0, 'legs of step 10')}
    late, _, _ = _late_node(reports, {'plant': 100.0, 'controller': 90.0}, 100.1)
    assert late == 'controller'


def test_start_gate_waits_are_not_stalls() -> None:
    reports = {'plant': _waits('plant', '', 30.0, 'start gate')}
    assert _late_node(reports, {'plant': 1.0}, 1.1) is None


def test_a_wait_for_a_node_at_its_start_gate_is_start_up() -> None:
    """The controller's gate opened first; the plant still waits at its gate: no stall."""
    at_gate = SimpleNamespace(node='plant', peer='', waited_s=9.0, step=0,
                              waiting_for='start gate: /clock not yet subscribed by trajectory',
                              state=LockstepReport.STATE_RUNNING)
    controller = _waits('controller', 'plant', 9.0, '/legs/state step 0 (plant)')
    controller.step = 0
    reports = {'plant': at_gate, 'controller': controller}
    assert _late_node(reports, {'plant': 5.0, 'controller': 5.0}, 5.1) is None
    # A node not up yet (no report) is start-up for the first step only.
    assert _late_node({'controller': controller}, {'controller': 5.0}, 5.1) is None
    controller.step = 7
    assert _late_node({'controller': controller}, {'controller': 5.0}, 5.1)[0] == 'plant'
    # Once the plant is past its gate (and waits for nothing), the same wait is a stall naming
    # it.
    controller.step = 0
    at_gate.waiting_for, at_gate.waited_s = '', 0.0
    assert _late_node(reports, {'plant': 5.0, 'controller': 5.0}, 5.1)[0] == 'plant'


def test_the_start_up_line_names_who_is_missing() -> None:
    plant = SimpleNamespace(waiting_for='start gate: /clock not yet subscribed by trajectory')
    recorder = SimpleNamespace(waiting_for='')
    text = _startup_text({'plant': plant, 'recorder': recorder},
                         ('recorder', 'plant', 'controller', 'trajectory'))
    assert text == ('plant at its start gate: /clock not yet subscribed by trajectory; '
                    'controller not up yet (no report); trajectory not up yet (no report)')
    assert _startup_text({'plant': recorder}, ('plant',)) == ''


def test_the_start_up_line_is_said_when_it_changes_and_every_10_s() -> None:
    said: list[str] = []
    spec = SimpleNamespace(scenario='heave_300mm', end_time_s=1.0, step_rate_hz=1000.0)
    progress = _LockstepProgress(spec, said.append)
    gate = SimpleNamespace(waiting_for='start gate: /clock not yet subscribed by trajectory')
    reports = {'plant': gate}
    for now in (3.0, 5.1, 7.2):
        progress(reports, now)
    assert len(said) == 1 and said[0].startswith('waiting for the nodes to connect: recorder')
    reports['recorder'] = SimpleNamespace(waiting_for='')
    progress(reports, 9.3)                    # who is missing changed: said at once
    progress(reports, 19.4)                   # unchanged, more than 10 s later: said again
    assert len(said) == 3 and 'recorder' not in said[1] and said[1] == said[2]
    reports = {n: SimpleNamespace(waiting_for='', step=250) for n in
               ('recorder', 'plant', 'controller', 'trajectory')}
    progress(reports, 21.5)
    assert said[-1] == 'heave_300mm: t = 0.25 / 1.00 s (25 %), 119 steps/s'
