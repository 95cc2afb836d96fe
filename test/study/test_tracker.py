"""The simulated pose tracker: stated noise and rate, its own seeded stream, both engines.

* :class:`PoseTracker` alone: position errors with the stated standard deviation per world
  axis, orientation errors a small world-axis rotation with the stated deviation, zero mean,
  the covariance in the message, the same seed the same bytes;
* in a run (in-process engine): one message every ``round(rate / tracker_rate)`` steps,
  stamped as the true motion, off by default, and switching it on changes no other message;
* the DDS engine records the same bytes (graph test).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from support.study_runs import SHORT, run_short, set_args
from stewart_sim.plant.tracker import PoseTracker, TrackerConfig

NOISE_M, NOISE_RAD = 5e-5, 1e-4
TRACKER = ('plant.tracker_rate_hz=100', f'plant.tracker_noise_m={NOISE_M!r}',
           f'plant.tracker_noise_rad={NOISE_RAD!r}')


def _decode(data: bytes):  # noqa: ANN202
    from stewart_ros.types import make_typestore

    return make_typestore().deserialize_cdr(data, 'geometry_msgs/msg/PoseWithCovarianceStamped')


def _rotation_error(q_meas: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Rotation vectors of R_meas R_true^T (world axes), (N, 3)."""
    from stewart_model.rotations import matrix_from_quaternion

    R = matrix_from_quaternion(q_meas) @ np.swapaxes(matrix_from_quaternion(q_true), -1, -2)
    angle = np.arccos(np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0],
                     R[:, 1, 0] - R[:, 0, 1]], axis=-1)
    return axis * (angle / (2.0 * np.sin(angle)))[:, None]


def test_noise_has_the_stated_spread_and_covariance() -> None:
    from stewart_ros.wire import quaternion_xyzw

    tracker = PoseTracker(TrackerConfig(100.0, NOISE_M, NOISE_RAD, seed=3), 1000.0, 1.2)
    assert tracker.every == 10
    pose = np.array([0.01, -0.02, 0.15, 0.05, -0.03, 0.2])
    n = 4000
    msgs = [_decode(tracker.message(10_000_000 * k, pose)) for k in range(n)]
    pos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                    for m in msgs])
    quat = np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                      m.pose.pose.orientation.z, m.pose.pose.orientation.w] for m in msgs])
    err = pos - (pose[:3] + [0.0, 0.0, 1.2])              # absolute z: heave + z_p0
    rot = _rotation_error(quat, np.tile(quaternion_xyzw(*pose[3:]), (n, 1)))
    # std of n normal samples: relative standard error 1/sqrt(2n) = 1.1 %; 5 % is > 4 sigma
    np.testing.assert_allclose(err.std(axis=0), NOISE_M, rtol=0.05)
    np.testing.assert_allclose(rot.std(axis=0), NOISE_RAD, rtol=0.05)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * NOISE_M / math.sqrt(n))
    assert np.all(np.abs(rot.mean(axis=0)) < 4 * NOISE_RAD / math.sqrt(n))
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-15)
    cov = np.asarray(msgs[0].pose.covariance).reshape(6, 6)
    np.testing.assert_array_equal(cov, np.diag([NOISE_M ** 2] * 3 + [NOISE_RAD ** 2] * 3))
    assert msgs[0].header.frame_id == 'world' and msgs[5].header.stamp.nanosec == 50_000_000


def test_same_seed_same_bytes_other_seed_other_bytes() -> None:
    def stream(seed: int) -> list[bytes]:
        t = PoseTracker(TrackerConfig(50.0, NOISE_M, NOISE_RAD, seed), 1000.0, 1.0)
        return [t.message(k, np.zeros(6)) for k in range(5)]
    assert stream(1) == stream(1)
    assert stream(1) != stream(2)
    silent = PoseTracker(TrackerConfig(50.0, 0.0, 0.0, 1), 1000.0, 1.0)
    m = _decode(silent.message(0, np.zeros(6)))
    assert (m.pose.pose.position.z, m.pose.pose.orientation.w) == (1.0, 1.0)


def test_bad_rates_are_refused() -> None:
    from stewart_model.errors import ParameterError

    with pytest.raises(ParameterError, match='above the plant step rate'):
        PoseTracker(TrackerConfig(2000.0), 1000.0, 1.0)
    with pytest.raises(ParameterError, match='rate_hz must be > 0'):
        PoseTracker(TrackerConfig(0.0), 1000.0, 1.0)
    with pytest.raises(ParameterError, match='noise_m: must be finite and >= 0'):
        TrackerConfig(100.0, -1.0)


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp('tracker')
    noisy = ('plant.length_noise_m=1.0e-6', 'plant.seed=5')
    run_short(root / 'off', noisy)
    run_short(root / 'on', (*noisy, *TRACKER))
    return {'off': root / 'off', 'on': root / 'on'}


def test_tracker_in_a_run_samples_the_true_pose(bags: dict[str, Path]) -> None:
    from stewart_sim.bags import read_messages

    stamp = lambda m: m.header.stamp.sec * 10**9 + m.header.stamp.nanosec  # noqa: E731
    tracked = {stamp(m.msg): m.msg for m in read_messages(bags['on'], ['/tracker/pose'])}
    true = {stamp(m.msg): m.msg for m in read_messages(bags['on'], ['/platform/true_motion'])}
    assert sorted(tracked) == [10_000_000 * k for k in range(341)]   # 3.4 s at 100 Hz
    assert set(tracked) <= set(true)
    err = np.array([[tracked[s].pose.pose.position.x - true[s].pose.position.x,
                     tracked[s].pose.pose.position.z - true[s].pose.position.z]
                    for s in sorted(tracked)])
    np.testing.assert_allclose(err.std(axis=0), NOISE_M, rtol=0.25)   # 341 samples: 4 sigma


def test_switching_the_tracker_on_changes_nothing_else(bags: dict[str, Path]) -> None:
    """The tracker has its own random stream.

    The leg sensors' noise (same seed) and every other message are the same bytes with the
    tracker on.
    """
    from stewart_sim.bags import bag_topics, read_messages

    off, on = bag_topics(bags['off']), bag_topics(bags['on'])
    assert set(on) - set(off) == {'/tracker/pose'}

    def raw(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
        out: dict[str, list[tuple[int, bytes]]] = {}
        for m in read_messages(bag, sorted(off), raw=True):
            out.setdefault(m.topic, []).append((m.log_time_ns, bytes(m.raw)))
        return out
    a, b = raw(bags['off']), raw(bags['on'])
    assert a.keys() == b.keys() and len(a['/legs/state']) == 3401
    for topic in a:
        assert a[topic] == b[topic], topic


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(900)
def test_dds_engine_records_the_same_tracker_bytes(tmp_path: Path) -> None:
    import subprocess

    from stewart_sim.bags import compare_bags_exact
    from stewart_sim.engines.procs import resolve_executable, ros_environment

    exe = resolve_executable('stewart_sim', 'stewart-sim')
    for engine in ('dds', 'inprocess'):
        out = subprocess.run([str(exe), 'run', 'heave_300mm', '--engine', engine, '--out',
                              str(tmp_path / engine), '--no-analysis',
                              *set_args((*SHORT, *TRACKER, 'plant.initial_state=equilibrium'))],
                             env=ros_environment(), capture_output=True, text=True, timeout=800)
        assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    diff = compare_bags_exact(tmp_path / 'dds' / 'bag', tmp_path / 'inprocess' / 'bag')
    assert diff.identical, diff
    assert diff.topics['/tracker/pose'] == 341
