"""Tests through the reference bags of the two paper scenarios (bags/).

(a) a fresh lockstep run of each scenario, recorded the same way, equals its reference bag
    message for message (exactly, on a machine with the recording's fingerprint; elsewhere
    within stated rounding bounds, see below);
(b) the analysis of each reference bag gives the documented metrics (bags/<scenario>.
    expected_metrics.json, written by tools/record_reference_bags.sh), and its headline numbers
    agree with an independent computation straight from the bag's messages;
(c) replaying a reference bag republishes every message intact (independent subscriber);
(d) each bag opens with rosbags' AnyReader and with the independent mcap + mcap_ros2 reader.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from stewart_sim.analysis.load import load_run
from stewart_sim.analysis.metrics import compare_bags, compute_metrics
from stewart_sim.bags import bag_custom_data, compare_bags_exact
from stewart_sim.engines.procs import resolve_executable, ros_environment, start_node
from stewart_sim.engines.scenario import machine_fingerprint

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ('heave_300mm', 'roll_13deg')
RECORD_RATE_HZ = 100.0
# Lockstep runs are bit-identical on one machine (same CPU, numpy and numba: the bag's
# stewart/machine). On another CPU, glibc's libm may round a last bit differently (its
# functions pick code paths by CPU): roll_13deg, recorded on an Intel Xeon and run on an AMD
# EPYC, first differs by 1e-22 m at 0.82 s. The plant keeps such a difference at its own size
# (the true pose stays within 5e-9 over the run), but the encoders quantise: once a true
# length lies within it of a count boundary, that reading moves by one count, and everything
# computed from the readings (velocity from counts, feedback, currents, load cells, the
# platform's acceleration) moves by what one count causes. So on another machine: the same
# messages at the same stamps, the true pose within TOLERANCE, leg readings within two counts,
# and the run's metrics within METRICS_REL (the feedback RMS excepted: it is made of count
# flips, ~2 mA).
TOLERANCE = 1e-7
ENCODER_QUANTUM_M = 0.01 / 131072             # screw lead / counts per revolution [m]
CROSS_MACHINE_TOLERANCES = {
    **{f'/platform/true_motion/pose.{f}': TOLERANCE
       for f in ('position.x', 'position.y', 'position.z', 'orientation.x', 'orientation.y',
                 'orientation.z', 'orientation.w')},
    '/legs/state/length_m': 2.0 * ENCODER_QUANTUM_M + 1e-12,
    '/joint_states/position': 2.0 * ENCODER_QUANTUM_M + 1e-12}
METRICS_REL = 1e-3


def ref_bag(scenario: str) -> Path:
    return ROOT / 'bags' / scenario


@pytest.mark.parametrize('scenario', SCENARIOS)
def test_reference_bag_opens_with_two_independent_readers(scenario: str) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    bag = ref_bag(scenario)
    assert (bag / 'metadata.yaml').is_file()
    with AnyReader([bag]) as reader:
        counts_rosbags = Counter(c.topic for c, _, _ in reader.messages())
        conn = next(c for c in reader.connections if c.topic == '/legs/currents')
        _, _, raw = next(reader.messages(connections=[conn]))
        first = reader.deserialize(raw, conn.msgtype)
        assert len(first.total_a) == 6
        assert conn.msgtype == 'stewart_interfaces/msg/ActuatorCurrents'
    counts_mcap: Counter[str] = Counter()
    (mcap_file,) = bag.glob('*.mcap')
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            counts_mcap[channel.topic] += 1
            if channel.topic == '/legs/currents' and counts_mcap[channel.topic] == 1:
                assert schema.encoding == 'ros2msg'
                np.testing.assert_array_equal(decoded.total_a, first.total_a)
    assert counts_mcap == counts_rosbags
    assert bag.stat().st_size < 10e6 or sum(f.stat().st_size for f in bag.iterdir()) < 10e6


@pytest.mark.parametrize('scenario', SCENARIOS)
def test_analysis_of_reference_bag_gives_documented_metrics(scenario: str) -> None:
    bag = ref_bag(scenario)
    expected = json.loads((ROOT / 'bags' / f'{scenario}.expected_metrics.json').read_text())
    metrics = compute_metrics(load_run(bag))
    assert metrics['main_dof'] == expected['main_dof']
    for dof, entry in expected['tracking'].items():
        assert metrics['tracking'][dof]['rms_error'] == pytest.approx(entry['rms_error'],
                                                                      rel=1e-9, abs=1e-15)
    for leg, entry in expected['legs'].items():
        assert metrics['legs'][leg]['feedforward_rms_a'] == pytest.approx(
            entry['feedforward_rms_a'], rel=1e-9)
        assert metrics['legs'][leg]['feedback_rms_a'] == pytest.approx(
            entry['feedback_rms_a'], rel=1e-9)


@pytest.mark.parametrize('scenario', SCENARIOS)
def test_headline_metrics_agree_with_an_independent_computation(scenario: str) -> None:
    """RMS tracking error of the main DOF and current RMS, computed here from raw messages."""
    from rosbags.highlevel import AnyReader

    from stewart_model.rotations import rpy_from_quaternion

    bag = ref_bag(scenario)
    series: dict[str, dict[int, object]] = {'/platform/demand': {}, '/platform/true_motion': {},
                                            '/legs/currents': {}}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in series]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            series[conn.topic][stamp] = msg
    stamps = sorted(set(series['/platform/demand']) & set(series['/platform/true_motion']))

    def dof_value(msg, dof: int) -> float:  # noqa: ANN001
        p, q = msg.pose.position, msg.pose.orientation
        if dof < 3:
            return (p.x, p.y, p.z)[dof]
        return float(rpy_from_quaternion(np.array([q.x, q.y, q.z, q.w]))[dof - 3])

    metrics = compute_metrics(load_run(bag))
    main = ('x', 'y', 'z', 'roll', 'pitch', 'yaw').index(metrics['main_dof'])
    err = np.array([dof_value(series['/platform/true_motion'][s], main)
                    - dof_value(series['/platform/demand'][s], main) for s in stamps])
    rms = math.sqrt(float(np.mean(err ** 2)))
    assert metrics['tracking'][metrics['main_dof']]['rms_error'] == pytest.approx(rms, rel=1e-6)
    ff = np.array([m.feedforward_a for m in series['/legs/currents'].values()])
    fb = np.array([m.feedback_a for m in series['/legs/currents'].values()])
    for i in range(6):
        leg = metrics['legs'][f'leg_{i + 1}']
        assert leg['feedforward_rms_a'] == pytest.approx(np.sqrt(np.mean(ff[:, i] ** 2)), rel=1e-6)
        assert leg['feedback_rms_a'] == pytest.approx(np.sqrt(np.mean(fb[:, i] ** 2)), rel=1e-6)


@pytest.mark.slow
@pytest.mark.timeout(1500)
@pytest.mark.parametrize('scenario', SCENARIOS)
def test_fresh_lockstep_run_equals_reference_bag(scenario: str, tmp_path: Path) -> None:
    """A fresh run equals the reference bag message for message.

    In-process engine: test_engines.py holds the DDS engine to it.
    """
    exe = resolve_executable('stewart_sim', 'stewart-sim')
    out = subprocess.run([str(exe), 'run', scenario, '--engine', 'inprocess', '--out',
                          str(tmp_path / 'run'), '--record-rate-hz', str(RECORD_RATE_HZ),
                          '--no-analysis'], env=ros_environment(), capture_output=True,
                         text=True, timeout=1800)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    fresh, ref = tmp_path / 'run' / 'bag', ref_bag(scenario)
    same_machine = bag_custom_data(ref).get('stewart/machine') == machine_fingerprint()
    diff = compare_bags_exact(ref, fresh, ignore_custom=('stewart/engine', 'stewart/machine',
                                                        'stewart/plant_params',
                                                        'stewart/controller_params'))
    if same_machine:
        assert diff.identical, diff
        return
    # Another machine: the bounds above (the messages and stamps, the true pose, the
    # readings; any other field may differ by what an encoder count causes).
    # (The largest finite tolerance: a text field that differs or a NaN in one bag only
    # counts as inf and still fails.)
    report = compare_bags(ref, fresh, tolerance=sys.float_info.max,
                          field_tolerances=CROSS_MACHINE_TOLERANCES, max_unmatched_fraction=0.0)
    assert report.passed, [d for d in report.diffs if not d.max_abs_diff <= d.tolerance]
    a, b = compute_metrics(load_run(ref)), compute_metrics(load_run(fresh))
    for dof, entry in a['tracking'].items():
        assert b['tracking'][dof]['rms_error'] == pytest.approx(entry['rms_error'],
                                                                rel=METRICS_REL, abs=1e-12)
    for dof, entry in a['coupling'].items():
        assert b['coupling'][dof]['peak_excursion'] == pytest.approx(
            entry['peak_excursion'], rel=METRICS_REL, abs=1e-12)
    for leg, entry in a['legs'].items():
        for key in ('feedforward_rms_a', 'total_rms_a', 'peak_total_a', 'peak_force_n'):
            assert b['legs'][leg][key] == pytest.approx(entry[key], rel=METRICS_REL)


@pytest.mark.graph
def test_replay_republishes_every_message_intact(tmp_path: Path) -> None:
    """Replay the heave reference bag; an independent subscriber checks counts and values."""
    import rclpy
    from rclpy.node import Node
    from rosbags.highlevel import AnyReader

    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from stewart_interfaces.msg import ActuatorCurrents

    bag = ref_bag('heave_300mm')
    with AnyReader([bag]) as reader:
        conn = next(c for c in reader.connections if c.topic == '/legs/currents')
        expected = {}
        for _, _, raw in reader.messages(connections=[conn]):
            m = reader.deserialize(raw, conn.msgtype)
            expected[(m.header.stamp.sec, m.header.stamp.nanosec)] = list(m.total_a)
    env = ros_environment()
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('replay_checker', context=context)
    got: dict[tuple[int, int], list[float]] = {}
    # A deep reader queue: the check is about what the replay sends, not about this test
    # process keeping up with a depth-10 queue.
    deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(ActuatorCurrents, '/legs/currents', lambda m: got.__setitem__(
        (m.header.stamp.sec, m.header.stamp.nanosec), list(m.total_a)), deep)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    proc = start_node('stewart_sim', 'replay', [
        '--ros-args', '-p', f'bag:={bag}', '-p', 'rate:=2.0', '-p', 'topics:=[/legs/currents]',
        '-p', 'wait_for_subscribers:=1', '-p', 'start_delay_s:=1.0'], env=env,
        log_path=tmp_path / 'replay.log')
    try:
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(20):  # what is still in flight after the replay exits
            executor.spin_once(timeout_sec=0.05)
        assert proc.poll() == 0, proc.log_tail()
    finally:
        proc.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert got.keys() == expected.keys()
    assert all(got[k] == expected[k] for k in expected)
