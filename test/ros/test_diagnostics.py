"""/diagnostics (issue #23, item 4): each node's facts -> DiagnosticStatus list, and the node side.

The pure functions are tested on the nodes' own status messages (no rclpy context); one graph
test starts a lockstep plant alone, which waits at its start gate, and reads on ``/diagnostics``
that it waits and for whom, under its namespace.
"""
from __future__ import annotations

import subprocess
import time
from typing import Any

import pytest

from stewart_interfaces.msg import ControllerStatus, PlantStatus, TrajectoryStatus
from stewart_ros.diagnostics import (ERROR, OK, WARN, LoopFacts, controller_statuses,
                                     loop_status, plant_statuses, to_message,
                                     trajectory_statuses)

RUNNING, WAITING, FINISHED, FAILED = 0, 1, 2, 3


def facts(**kw) -> LoopFacts:
    base = dict(node='/platform_a/plant', state=RUNNING, step=1200, steps_per_wall_s=850.0,
                stall_warning_s=2.0)
    return LoopFacts(**{**base, **kw})


def test_loop_running_is_ok_and_carries_rate_namespace_and_counters() -> None:
    d = loop_status(facts(counters={'deadline_misses': 0}))
    assert d.level == OK
    assert d.name == '/platform_a/plant: loop'
    assert d.hardware_id == 'stewart:/platform_a'
    assert d.values['steps_per_wall_s'] == '850.0' and d.values['deadline_misses'] == '0'
    assert loop_status(facts(node='/plant')).hardware_id == 'stewart:/'


def test_loop_at_the_start_gate_names_whom_it_waits_for() -> None:
    d = loop_status(facts(step=0, at_gate=True,
                          waiting_for='start gate: /clock not yet subscribed by trajectory'))
    assert d.level == WARN and 'trajectory' in d.message


def test_loop_stall_warns_only_past_the_stall_threshold() -> None:
    wait = dict(waiting_for='/legs/currents step 12 (controller)', peer='controller')
    assert loop_status(facts(**wait, waited_s=0.5)).level == OK
    d = loop_status(facts(**wait, waited_s=3.0, state=WAITING))
    assert d.level == WARN and 'stalled 3.0 s' in d.message and 'controller' in d.message
    assert d.values['peer'] == 'controller'


def test_a_long_realtime_wait_warns_without_lockstep_wording() -> None:
    wait = dict(waiting_for='/legs/state: the first LegState (plant)', peer='plant',
                timing_mode='realtime')
    d = loop_status(facts(**wait, waited_s=3.0, state=WAITING))
    assert d.level == WARN and d.message == 'waiting 3.0 s for ' + wait['waiting_for']
    assert 'stalled' not in d.message


def test_loop_failed_is_an_error_and_counted_events_warn() -> None:
    d = loop_status(facts(state=FAILED, message='2 publishers of /legs/state'))
    assert d.level == ERROR and '2 publishers' in d.message
    d = loop_status(facts(counters={'deadline_misses': 3, 'watchdog_trips': 0}))
    assert d.level == WARN and 'deadline_misses 3' in d.message
    assert loop_status(facts(state=FINISHED)).level == OK


def _plant(**kw) -> PlantStatus:
    msg = PlantStatus(mode=PlantStatus.MODE_RUNNING, mode_name='running', sim_time_s=1.2,
                      achieved_rate_hz=998.0)
    for k, v in kw.items():
        setattr(msg, k, v)
    return msg


def test_plant_modes() -> None:
    f = facts()
    assert [d.level for d in plant_statuses(f, _plant())] == [OK, OK]
    assert len(plant_statuses(f, None)) == 1           # before the first status
    end = plant_statuses(f, _plant(mode=PlantStatus.MODE_END_STOP, mode_name='end_stop',
                                   on_end_stop=[False, True, False, False, False, True]))[1]
    assert end.level == WARN and 'legs 2,6' in end.message
    safe = plant_statuses(f, _plant(mode=PlantStatus.MODE_SAFE_STATE, mode_name='safe_state',
                                    watchdog_trips=1, message='no command for 0.1 s'))[1]
    assert safe.level == ERROR and 'no command' in safe.message
    assert safe.values['watchdog_trips'] == '1'
    rt = plant_statuses(facts(timing_mode='realtime'), _plant())[1]
    assert '998 Hz achieved' in rt.message and rt.values['achieved_rate_hz'] == '998.0'


def _controller(**kw) -> ControllerStatus:
    msg = ControllerStatus(feedforward_model='enhanced', demand_valid=True, legs_fresh=True)
    for k, v in kw.items():
        setattr(msg, k, v)
    return msg


def test_controller_saturation_stale_feedback_and_bad_demands() -> None:
    f = facts(node='/controller')
    assert controller_statuses(f, _controller())[1].level == OK
    sat = controller_statuses(f, _controller(saturated=[True] + [False] * 5,
                                             saturation_events=7))[1]
    assert sat.level == WARN and 'legs 1' in sat.message and sat.values['saturation_events'] == '7'
    assert controller_statuses(f, _controller(legs_fresh=False))[1].level == ERROR
    assert controller_statuses(f, _controller(demand_valid=False,
                                              rejected_demands=2))[1].level == WARN


def test_trajectory_progress_and_refusal() -> None:
    f = facts(node='/trajectory')
    ok = trajectory_statuses(f, TrajectoryStatus(profile='heave_300mm', state=1, elapsed_s=0.5,
                                                 duration_s=2.0))[1]
    assert ok.level == OK and 'running' in ok.message
    refused = trajectory_statuses(f, TrajectoryStatus(profile='p', state=3,
                                                      message='leg 2 beyond its stroke'))[1]
    assert refused.level == ERROR and 'stroke' in refused.message


def test_to_message_builds_the_array() -> None:
    from builtin_interfaces.msg import Time

    msg = to_message(plant_statuses(facts(), _plant()), Time(sec=3))
    assert [s.name for s in msg.status] == ['/platform_a/plant: loop', '/platform_a/plant: plant']
    assert msg.status[0].level == bytes([OK]) and msg.header.stamp.sec == 3
    assert {kv.key for kv in msg.status[1].values} >= {'mode', 'achieved_rate_hz'}


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_a_plant_alone_says_on_diagnostics_whom_it_waits_for(graph_env: dict) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from stewart_sim.engines.procs import resolve_executable

    exe = resolve_executable('stewart_sim', 'plant')
    proc = subprocess.Popen([str(exe), '--ros-args', '-r', '__ns:=/platform_d'], env=graph_env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context)
    got: list = []
    try:
        node = Node('diag_observer', context=context)
        node.create_subscription(DiagnosticArray, '/diagnostics', got.append, 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 240.0

        def loop() -> Any:
            for msg in reversed(got):
                for s in msg.status:
                    if s.name == '/platform_d/plant: loop' and 'controller' in s.message:
                        return s
            return None

        while loop() is None and time.monotonic() < deadline:
            assert proc.poll() is None
            executor.spin_once(timeout_sec=0.2)
        assert got, 'no /diagnostics from the plant'
        status = loop()
        assert status is not None, [s.message for m in got for s in m.status]
        # At its gate, naming the peer it waits for (the first reports say 'not checked yet').
        assert status.level == bytes([WARN]) and 'start gate' in status.message
        assert status.hardware_id == 'stewart:/platform_d'
        assert {s.name for s in got[-1].status} == {'/platform_d/plant: loop',
                                                    '/platform_d/plant: plant'}
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        rclpy.try_shutdown(context=context)
