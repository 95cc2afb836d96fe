"""Plant node in-process.

Lockstep protocol (start gate, no wall-clock fallback, end time, recorder window, stall
report), rejection, realtime watchdog, reset, markers.
"""
from __future__ import annotations

import re

import subprocess
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from stewart_ros import convert
from stewart_ros.topics import (QOS_CLOCK, QOS_DISPLAY, QOS_STATUS, QOS_STREAM,
                                    SERVICE_RESET_PLANT, TOPIC_CLOCK, TOPIC_CURRENTS,
                                    TOPIC_JOINT_STATES, TOPIC_LEG_STATE, TOPIC_MARKERS,
                                    TOPIC_PLANT_STATUS, TOPIC_TRUE_MOTION)
from stewart_interfaces.msg import ActuatorCurrents, LegState, PlantStatus, PlatformMotion
from stewart_interfaces.srv import ResetPlant
from stewart_model import default_platform
from stewart_model.actuator import motor_current
from stewart_model.dynamics import inverse_dynamics
from stewart_sim.plant.node import PlantNode
from stewart_sim.engines.procs import start_node

STATIC = None


def static_currents() -> list[float]:
    global STATIC
    if STATIC is None:
        p = default_platform()
        f = inverse_dynamics(p, np.zeros(6), np.zeros(6), np.zeros(6), 'exact').axial_force_n
        STATIC = motor_current(p.params.actuator, f, 0.0).current_a.tolist()
    return STATIC


class Probe(Node):
    """Records what the plant publishes and sends commands."""

    def __init__(self, context) -> None:  # noqa: ANN001
        super().__init__('probe', context=context)
        self.legs: list[LegState] = []
        self.clock: list[Clock] = []
        self.motion: list[PlatformMotion] = []
        self.status: list[PlantStatus] = []
        self.markers: list[MarkerArray] = []
        self.joints: list = []
        self.create_subscription(LegState, TOPIC_LEG_STATE, self.legs.append, QOS_STREAM)
        self.create_subscription(Clock, TOPIC_CLOCK, self.clock.append, QOS_CLOCK)
        self.create_subscription(PlatformMotion, TOPIC_TRUE_MOTION, self.motion.append,
                                 QOS_STREAM)
        self.create_subscription(PlantStatus, TOPIC_PLANT_STATUS, self.status.append,
                                 QOS_STATUS)
        self.create_subscription(MarkerArray, TOPIC_MARKERS, self.markers.append, QOS_DISPLAY)
        self.create_subscription(convert.JointState, TOPIC_JOINT_STATES, self.joints.append,
                                 QOS_STREAM)
        self.pub = self.create_publisher(ActuatorCurrents, TOPIC_CURRENTS, QOS_STREAM)
        self.reset = self.create_client(ResetPlant, SERVICE_RESET_PLANT)

    def send(self, step: int, currents: list[float] | None = None,
             stamp_ns: int = 0) -> None:
        msg = ActuatorCurrents()
        msg.step = step
        msg.header.stamp = convert.stamp_from_ns(stamp_ns)
        msg.total_a = list(static_currents() if currents is None else currents)
        self.pub.publish(msg)

    def last_stamp_ns(self) -> int:
        return convert.ns_from_stamp(self.legs[-1].header.stamp) if self.legs else -1


def make_plant(harness, **overrides) -> PlantNode:  # noqa: ANN001
    # The probe stands in for controller and trajectory: a count gate (the default names them).
    params = {'rate_hz': 1000.0, 'watchdog_timeout_s': 5.0, 'monitor_rate_hz': 0.0,
              'wait_for_subscribers': ['/legs/state=1'], **overrides}
    node = PlantNode(context=harness.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])
    return harness.add(node)


def test_lockstep_steps_exactly_once_per_matching_command(harness) -> None:
    plant = make_plant(harness)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    assert probe.last_stamp_ns() == 0
    for k in range(5):
        probe.send(k)
        assert harness.spin_until(lambda k=k: probe.last_stamp_ns() == (k + 1) * 1_000_000)
    # A repeat of an applied command, and a command for a future step, do not step the plant;
    # the future step is a foreign step sequence (another commander), not a bad command.
    probe.send(2)
    probe.send(9)
    assert harness.spin_until(lambda: 'foreign step sequence' in plant.io.conflict)
    harness.spin_for(0.2)
    assert plant.io.rejected == 0
    assert plant.core.step_index == 5
    assert probe.last_stamp_ns() == 5_000_000  # not advanced
    # Every step was published exactly once: no re-publication in lockstep.
    stamps = [convert.ns_from_stamp(m.header.stamp) for m in probe.legs]
    assert stamps == [k * 1_000_000 for k in range(6)]
    assert convert.ns_from_stamp(probe.clock[-1].clock) == 5_000_000
    # Static equilibrium currents: the platform stays where it is.
    assert np.max(np.abs(plant.core.outputs.pose)) < 1e-6
    js = probe.joints[-1]
    assert list(js.name) == [f'leg_{i}' for i in range(1, 7)]
    np.testing.assert_allclose(js.position, probe.legs[-1].length_m)


def test_monitor_rate_decimates_only_the_monitoring_topics(harness) -> None:
    """monitor_rate_hz 250 at 1 kHz: JointState and true motion every 4th step.

    LegState and /clock every step (the control loop never loses a sample).
    """
    make_plant(harness, monitor_rate_hz=250.0)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    for k in range(12):
        probe.send(k)
        assert harness.spin_until(lambda k=k: probe.last_stamp_ns() == (k + 1) * 1_000_000)
    harness.spin_for(0.1)
    leg_steps = {convert.ns_from_stamp(m.header.stamp) // 1_000_000 for m in probe.legs}
    motion_steps = {convert.ns_from_stamp(m.header.stamp) // 1_000_000 for m in probe.motion}
    joint_steps = {convert.ns_from_stamp(m.header.stamp) // 1_000_000 for m in probe.joints}
    assert leg_steps == set(range(13))
    assert motion_steps == joint_steps == {0, 4, 8, 12}


@pytest.mark.parametrize('bad', [[float('nan')] + [0.0] * 5, [0.0] * 5, [0.0] * 5 + [1e3]])
def test_invalid_commands_are_rejected_not_integrated(harness, bad) -> None:
    plant = make_plant(harness)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    msg = ActuatorCurrents()
    msg.step = 0
    if len(bad) == 6:
        msg.total_a = bad
        probe.pub.publish(msg)
    else:
        # A message that does not decode (truncated bytes) reaches the same check.
        from rclpy.serialization import serialize_message
        plant._on_lockstep_command(serialize_message(msg)[:60])
    assert harness.spin_until(lambda: plant.io.rejected >= 1)
    assert plant.core.step_index == 0
    assert harness.spin_until(lambda: any(s.rejected_commands >= 1 for s in probe.status))
    assert 'rejected' in plant.io.message


def test_lockstep_waits_for_a_late_command_and_reports_it_never_trips(harness) -> None:
    """No wall-clock fallback in lockstep: a missing command is waited for and reported.

    The watchdog is a realtime feature; the wait is reported on /lockstep/report naming the
    topic and the peer.
    """
    from stewart_interfaces.msg import LockstepReport
    from stewart_ros.topics import QOS_REPORT, TOPIC_LOCKSTEP_REPORT

    plant = make_plant(harness, watchdog_timeout_s=0.05, stall_warning_s=0.3)
    probe = harness.add(Probe(harness.context))
    reports: list = []
    probe.create_subscription(LockstepReport, TOPIC_LOCKSTEP_REPORT, reports.append, QOS_REPORT)
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    probe.send(0)
    assert harness.spin_until(lambda: plant.core.step_index == 1)
    assert harness.spin_until(lambda: any(r.state == LockstepReport.STATE_WAITING
                                          for r in reports), timeout_s=5.0)
    waiting = [r for r in reports if r.state == LockstepReport.STATE_WAITING][-1]
    assert waiting.peer == 'controller' and waiting.step == 1
    assert '/legs/currents step 1' in waiting.waiting_for and waiting.waited_s >= 0.3
    assert plant.core.step_index == 1 and plant.io.watchdog_trips == 0
    assert all(s.mode != PlantStatus.MODE_SAFE_STATE for s in probe.status)
    probe.send(1)                                        # the late command: the run goes on
    assert harness.spin_until(lambda: plant.core.step_index == 2)
    assert harness.spin_until(lambda: reports[-1].state == LockstepReport.STATE_RUNNING,
                              timeout_s=5.0)


def test_lockstep_run_ends_at_end_time(harness) -> None:
    plant = make_plant(harness, end_time_s=0.003)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    for k in range(3):
        probe.send(k)
        assert harness.spin_until(lambda k=k: plant.core.step_index == k + 1)
    assert harness.spin_until(lambda: any(s.mode == PlantStatus.MODE_FINISHED
                                          for s in probe.status))
    probe.send(3)                                        # after the end: not integrated
    harness.spin_for(0.2)
    assert plant.core.step_index == 3 and plant.io.finished and plant.io.rejected == 0


def test_recorder_window_holds_the_plant_until_acknowledged(harness) -> None:
    """With a recorder in the loop, step k is published only once step k - window is acked."""
    from stewart_ros.topics import QOS_PROGRESS, TOPIC_RECORDER_PROGRESS

    plant = make_plant(harness, recorder_window_steps=2)
    probe = harness.add(Probe(harness.context))
    ack = probe.create_publisher(Clock, TOPIC_RECORDER_PROGRESS, QOS_PROGRESS)
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0
                              and ack.get_subscription_count() > 0)
    probe.send(0)
    assert harness.spin_until(lambda: probe.last_stamp_ns() == 1_000_000)
    probe.send(1)                                        # step 2 needs the ack of step 0
    assert harness.spin_until(lambda: plant.core.step_index == 2)
    harness.spin_for(0.3)
    assert probe.last_stamp_ns() == 1_000_000            # integrated, held back
    ack.publish(Clock(clock=convert.stamp_from_ns(0)))
    assert harness.spin_until(lambda: probe.last_stamp_ns() == 2_000_000)
    probe.send(2)                                        # step 3 needs the ack of step 1
    assert harness.spin_until(lambda: plant.core.step_index == 3)
    harness.spin_for(0.2)
    assert probe.last_stamp_ns() == 2_000_000
    ack.publish(Clock(clock=convert.stamp_from_ns(1_000_000)))
    assert harness.spin_until(lambda: probe.last_stamp_ns() == 3_000_000)



def test_an_acknowledgement_sent_before_the_plant_matched_still_reaches_it(harness) -> None:
    """The recorder's newest ack is latched: a plant whose reader matches late still gets it.

    A volatile ack published before the match would be lost, and the plant would hold at its
    window for good (a CI run's stall: "waiting for /recorder/progress >= step 0").
    """
    from stewart_ros.topics import QOS_PROGRESS, TOPIC_RECORDER_PROGRESS

    probe = harness.add(Probe(harness.context))
    ack = probe.create_publisher(Clock, TOPIC_RECORDER_PROGRESS, QOS_PROGRESS)
    ack.publish(Clock(clock=convert.stamp_from_ns(1_000_000)))   # no reader yet
    harness.spin_for(0.1)
    plant = make_plant(harness, recorder_window_steps=2)
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0
                              and ack.get_subscription_count() > 0)
    for k in range(3):                                   # steps 2 and 3 need acks of 0 and 1
        probe.send(k)
        assert harness.spin_until(lambda k=k: probe.last_stamp_ns() == (k + 1) * 1_000_000)
    probe.send(3)                                        # step 4 needs the ack of step 2
    assert harness.spin_until(lambda: plant.core.step_index == 4)
    harness.spin_for(0.2)
    assert probe.last_stamp_ns() == 3_000_000            # held: no ack of step 2 yet

def test_realtime_watchdog_enters_safe_state_and_recovers(harness) -> None:
    plant = make_plant(harness, timing_mode='realtime', watchdog_timeout_s=0.2, rate_hz=200.0)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    probe.send(0)
    # No further command: after the timeout the plant holds in the safe state, time advances.
    assert harness.spin_until(lambda: any(s.mode == PlantStatus.MODE_SAFE_STATE
                                          for s in probe.status), timeout_s=5.0)
    k = plant.core.step_index
    assert harness.spin_until(lambda: plant.core.step_index > k + 20, timeout_s=5.0)
    assert plant.io.watchdog_trips == 1
    held = plant.core.outputs.pose.copy()
    assert np.max(np.abs(held[:3])) < 5e-3  # the hold action keeps the platform in place
    # One fresh valid command does not end the safe state (a dead controller's queue could
    # hold one, #25); HANDBACK_COMMANDS of them from a commander that keeps answering do.
    probe.send(plant.core.step_index)
    harness.spin_for(0.1)
    assert plant._safe
    _answer_until_handed_back(harness, plant, probe)



def test_realtime_command_grace_waits_for_a_late_answer_and_no_longer(harness) -> None:
    """At a tick with no new command the stepping thread gives it ``command_grace_s`` more.

    The wait the stepping loop makes at each tick (its lock held): an answer 2 ms late ends
    it at once and is this tick's; none ends it after the grace, at most half the period (a
    0.1 s grace at 10 Hz waits 0.05 s); with a new command already there, or no grace, or in
    the safe state, it does not wait at all.
    """
    import threading
    from dataclasses import replace

    plant = make_plant(harness, timing_mode='realtime', rate_hz=10.0, command_grace_s=0.1)
    counters = plant.reporter.counters

    def tick(answer_after_s: float | None) -> float:
        if answer_after_s is not None:
            def answer() -> None:
                time.sleep(answer_after_s)
                with plant._lock:                    # as _on_realtime_command does
                    plant._commands_taken += 1
                    plant._lock.notify()
            threading.Thread(target=answer, daemon=True).start()
        t0 = time.monotonic()
        with plant._lock:
            plant._await_command()
            plant._count_command()                   # the step applies what came
        return time.monotonic() - t0

    assert tick(0.002) < 0.045                     # ended by the answer, not the grace
    assert (counters['grace_waits'], counters['grace_answered']) == (1, 1)
    assert counters['fresh_command_steps'] == 1    # the late answer is this step's
    assert 0.05 <= tick(None) < 0.15               # no answer: half the period, no more
    assert (counters['grace_waits'], counters['grace_answered']) == (2, 1)
    plant._commands_taken += 1                     # a new command already there
    assert tick(None) < 0.01 and counters['grace_waits'] == 2
    plant._safe = True                             # no commander to wait for
    assert tick(None) < 0.01 and counters['grace_waits'] == 2
    plant._safe = False
    plant.cfg = replace(plant.cfg, command_grace_s=0.0)
    assert tick(None) < 0.01 and counters['grace_waits'] == 2

def _answer_until_handed_back(harness, plant, probe) -> None:
    """Answer the newest LegState, as a live controller does, until the safe state ends."""
    from stewart_sim.plant.node import HANDBACK_COMMANDS

    # Until handed back (bounded against hangs only): on a loaded machine an answer may reach
    # the plant after the watchdog and not count as fresh, so a fixed number may fall short.
    end = time.monotonic() + 20.0
    sent = 0
    while plant._safe and time.monotonic() < end:
        probe.send(plant.core.step_index, stamp_ns=probe.last_stamp_ns())
        sent += 1
        harness.spin_for(0.01)
    assert not plant._safe, f'still in the safe state after {sent} answers'
    assert sent >= HANDBACK_COMMANDS - 2, sent     # not long before the hand-back count


def test_realtime_late_commands_keep_the_safe_state_and_say_why(harness) -> None:
    """A command answering a LegState older than the watchdog is not fresh, and is named."""
    plant = make_plant(harness, timing_mode='realtime', watchdog_timeout_s=0.2, rate_hz=200.0)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    probe.send(0)
    assert harness.spin_until(lambda: plant._safe, timeout_s=5.0)
    assert harness.spin_until(lambda: plant.io.stamp_ns > int(0.6e9), timeout_s=5.0)
    for k in (1, 2, 3):                 # answers to a LegState 0.5 s old: late, each one
        probe.send(k, stamp_ns=plant.io.stamp_ns - int(0.5e9))
        harness.spin_for(0.05)
    assert harness.spin_until(lambda: plant.late_commands >= 3)
    assert plant._safe and plant.io.watchdog_trips == 1
    assert plant.reporter.counters['late_commands'] == plant.late_commands
    assert harness.spin_until(lambda: any('not fresh, the safe state holds' in s.message
                                          for s in probe.status), timeout_s=5.0)
    late = next(s.message for s in probe.status if 'not fresh' in s.message)
    assert re.search(r'LegState 0\.[45]\d\d s old \(> watchdog_timeout_s 0\.2 s\)', late), late
    # Commands answering the newest LegState are fresh: enough of them end the safe state.
    _answer_until_handed_back(harness, plant, probe)


def test_reset_service(harness) -> None:
    plant = make_plant(harness)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.reset.service_is_ready())
    req = ResetPlant.Request(pose=[0.0, 0.0, 0.9, 0.0, 0.0, 0.0], neutral=False)
    future = probe.reset.call_async(req)
    assert harness.spin_until(future.done)
    assert not future.result().success and 'reset refused' in future.result().message
    req = ResetPlant.Request(pose=[0.01, 0.0, 0.05, 0.0, 0.02, 0.0], neutral=False)
    future = probe.reset.call_async(req)
    assert harness.spin_until(future.done)
    assert future.result().success
    np.testing.assert_allclose(plant.core.outputs.pose, req.pose, atol=1e-12)
    assert plant.core.step_index == 0


def test_realtime_mode_steps_on_the_wall_clock_and_reports_rate(harness) -> None:
    plant = make_plant(harness, timing_mode='realtime', rate_hz=200.0, status_rate_hz=5.0,
                       watchdog_timeout_s=0.5)
    probe = harness.add(Probe(harness.context))
    # Simulated time starts with the first command (every node ready); before it, step 0.
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    harness.spin_for(0.2)
    assert plant.core.step_index == 0 and plant.io.mode == PlantStatus.MODE_WAITING
    probe.send(0)
    assert harness.spin_until(lambda: plant.core.step_index > 40, timeout_s=10.0)
    assert harness.spin_until(lambda: any(s.achieved_rate_hz > 0 and s.timing_mode == 'realtime'
                                          for s in probe.status), timeout_s=5.0)
    assert probe.markers and len(probe.markers[-1].markers) == 4


def test_realtime_reset_keeps_the_achieved_rate_non_negative_and_is_no_rejection(
        harness) -> None:
    """Issue #13 papercuts: the achieved rate after a reset, and the reset is no rejection.

    After a reset (step index back to 0) the achieved rate is never negative, and the reset is
    not a rejected command.
    """
    plant = make_plant(harness, timing_mode='realtime', rate_hz=200.0, status_rate_hz=20.0,
                       watchdog_timeout_s=5.0)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    probe.send(0)
    assert harness.spin_until(lambda: plant.core.step_index > 60, timeout_s=10.0)
    assert harness.spin_until(lambda: probe.reset.service_is_ready())
    n = len(probe.status)
    future = probe.reset.call_async(ResetPlant.Request(pose=[0.0] * 6, neutral=True))
    assert harness.spin_until(future.done) and future.result().success
    probe.send(0)
    assert harness.spin_until(lambda: len(probe.status) > n + 5, timeout_s=10.0)
    after = probe.status[n:]
    assert all(s.achieved_rate_hz >= 0.0 for s in after), [s.achieved_rate_hz for s in after]
    assert all(s.rejected_commands == 0 for s in probe.status)


def test_lockstep_status_reports_no_achieved_rate(harness) -> None:
    plant = make_plant(harness)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    for k in range(150):                       # 0.15 s: a periodic status (0.1 s) included
        probe.send(k)
        assert harness.spin_until(lambda: plant.core.step_index > k)
    assert harness.spin_until(lambda: len(probe.status) >= 2)
    assert all(s.achieved_rate_hz == 0.0 for s in probe.status)


def test_realtime_priority_is_applied_to_the_stepping_thread_or_refused_cleanly(harness) -> None:
    """SCHED_FIFO where permitted (the thread's policy says so); otherwise it still steps.

    The realtime plant puts this (the test's) process on SCHED_FIFO: a process it starts
    afterwards must not inherit it (SCHED_RESET_ON_FORK; an inherited policy once put every
    node process the suite started later on SCHED_FIFO), and the process is put back on
    normal scheduling at the end.
    """
    import os
    import subprocess
    import sys
    import threading

    from stewart_ros.realtime import make_process_normal

    def try_fifo(result: list) -> None:        # may this process use SCHED_FIFO at all?
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
            result.append(True)
        except OSError:
            result.append(False)
    permitted: list = []
    probe_thread = threading.Thread(target=try_fifo, args=(permitted,))
    probe_thread.start()
    probe_thread.join()
    interval = sys.getswitchinterval()
    try:
        plant = make_plant(harness, timing_mode='realtime', rate_hz=200.0, realtime_priority=10)
        probe = harness.add(Probe(harness.context))   # the start gate: a LegState subscriber
        assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
        probe.send(0)                                  # the first command starts the clock
        assert harness.spin_until(lambda: plant.core.step_index > 20, timeout_s=10.0)
        assert plant.realtime_priority_granted == permitted[0]
        policy = os.sched_getscheduler(plant._thread.native_id) & ~os.SCHED_RESET_ON_FORK
        assert (policy == os.SCHED_FIFO) == permitted[0]
        assert (os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK == os.SCHED_FIFO) \
            == permitted[0]                            # the whole process (make_process_realtime)
        child = subprocess.run(
            [sys.executable, '-c', 'import os; print(os.sched_getscheduler(0))'],
            capture_output=True, text=True, check=True, timeout=60)
        assert int(child.stdout) == os.SCHED_OTHER     # not inherited
    finally:
        make_process_normal()
        sys.setswitchinterval(interval)
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


def test_bad_parameter_is_a_clear_error(harness) -> None:
    from stewart_model.errors import ParameterError

    with pytest.raises(ParameterError, match="parameter timing_mode: 'bogus' is not valid; "
                       "valid: one of 'lockstep', 'realtime'"):
        make_plant(harness, timing_mode='bogus')
    with pytest.raises(ParameterError, match=r'parameter rate_hz: -5.0 is out of range; valid: '
                       r'\[10, 100000\] Hz'):
        make_plant(harness, rate_hz=-5.0)


@pytest.mark.graph
def test_installed_plant_exits_with_a_message_on_bad_parameters(graph_env, tmp_path) -> None:
    proc = start_node('stewart_sim', 'plant', ['--ros-args', '-p', 'safe_action:=brake'],
                      env=graph_env, log_path=tmp_path / 'plant.log')
    try:
        code = proc.popen.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.stop()
        raise
    assert code == 2
    assert "plant: invalid configuration: parameter safe_action: 'brake' is not valid; valid: " \
        "one of 'hold', 'zero'" in proc.log_tail()
    assert 'Traceback' not in proc.log_tail()


def test_a_command_after_the_stepping_thread_ended_does_not_restart_it(harness) -> None:
    """A command after the realtime thread ended does not start it a second time.

    As while the context shuts down: it raised, and the executor logged a FATAL callback
    exception.
    """
    plant = make_plant(harness, timing_mode='realtime', watchdog_timeout_s=5.0, rate_hz=200.0)
    probe = harness.add(Probe(harness.context))
    assert harness.spin_until(lambda: probe.legs and probe.pub.get_subscription_count() > 0)
    probe.send(0)
    assert harness.spin_until(lambda: plant.core.step_index > 5, timeout_s=5.0)
    plant._running = False                  # the loop's exit when the context goes down
    plant._thread.join(timeout=5.0)
    assert not plant._thread.is_alive()
    plant._running = True                   # the callback still runs once more
    n = plant.io.rejected
    probe.send(1)
    harness.spin_for(0.3)                    # raised out of spin_once before the fix
    assert plant.io.rejected == n and not plant._thread.is_alive()
