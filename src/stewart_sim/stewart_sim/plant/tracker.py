"""A simulated external pose tracker (a laser tracker or a camera system) on the plant.

The kinematic calibration (:mod:`stewart_model.calibration`, ``stewart-sim calibrate``) needs
the platform's pose measured independently of the legs. :class:`PoseTracker` samples the
plant's *true* pose every ``every`` plant steps and adds the noise of a real tracker:

* position: independent Gaussian errors on the world x, y, z, standard deviation
  ``noise_m`` each;
* orientation: a small rotation ``delta`` about the *world* axes applied to the true
  orientation, ``R_meas = Exp(delta) R_true``, each component of ``delta`` Gaussian with
  standard deviation ``noise_rad`` (the model of
  :func:`stewart_model.calibration.simulate_measurements`).

No latency and no bias: the measurement of step ``k`` is stamped ``t_k`` and refers to the
state at ``t_k``. Its random numbers come from a generator of its own,
``numpy.random.default_rng([seed, TRACKER_STREAM])``, so switching the tracker on or off
changes no other noise of the plant, and the same seed gives the same measurements.

It publishes ``geometry_msgs/PoseWithCovarianceStamped`` on ``/tracker/pose`` (frame
``world``): the pose of the platform frame (origin ``p``, absolute ``z`` as in
``/platform/true_motion``) and the stated noise as the covariance, ``diag(noise_m^2 x 3,
noise_rad^2 x 3)`` (rotation about the fixed X, Y, Z axes, the ROS convention). The bytes are
built here once for both engines (:class:`stewart_sim.plant.adapter.PlantIO` calls
:meth:`PoseTracker.message`), so the DDS and the in-process bags hold the same messages.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np
from numpy.typing import NDArray

from stewart_model.errors import ParameterError

__all__ = ['TRACKER_STREAM', 'TrackerConfig', 'PoseTracker', 'quaternion_multiply',
           'rotation_vector_quaternion']

#: Second word of the tracker's seed: its own random stream, independent of the sensors'.
TRACKER_STREAM = 0x7472

#: A pose argument: (x, y, heave, roll, pitch, yaw) as a sequence or a float array.
PoseVector = Union[Sequence[float], NDArray[np.float64]]


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker's rate and noise.

    Attributes
    ----------
    rate_hz : float
        Measurement rate in simulated time [Hz]; 0 = no tracker. Measured every
        ``round(step_rate_hz / rate_hz)`` plant steps.
    noise_m : float
        Position noise per world axis, standard deviation [m].
    noise_rad : float
        Orientation noise, standard deviation of each world-axis component of the small
        rotation applied to the true orientation [rad].
    seed : int
        Seed (with :data:`TRACKER_STREAM`) of the tracker's generator.
    """

    rate_hz: float = 0.0
    noise_m: float = 0.0
    noise_rad: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ('rate_hz', 'noise_m', 'noise_rad'):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(f'tracker {name}: must be finite and >= 0, got '
                                     f'{getattr(self, name)!r}.')

    @property
    def enabled(self) -> bool:
        """A tracker is simulated."""
        return self.rate_hz > 0.0


def quaternion_multiply(a: Sequence[float], b: Sequence[float]
                        ) -> tuple[float, float, float, float]:
    """Return the Hamilton product ``a b`` of quaternions in ``(x, y, z, w)`` order.

    Rotation ``b`` first, then ``a``.
    """
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def rotation_vector_quaternion(v: Sequence[float]) -> tuple[float, float, float, float]:
    """Return the unit quaternion ``(x, y, z, w)`` of the rotation vector ``v`` [rad]: Exp(v)."""
    theta = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if theta == 0.0:
        return (0.0, 0.0, 0.0, 1.0)
    s = math.sin(0.5 * theta) / theta
    return (s * v[0], s * v[1], s * v[2], math.cos(0.5 * theta))


class PoseTracker:
    """Noisy measurements of the plant's pose (module docstring).

    Parameters
    ----------
    config : TrackerConfig
    step_rate_hz : float
        The plant's step rate [Hz].
    neutral_height_m : float
        ``z_p0`` of the plant: the message carries the absolute height ``heave + z_p0``.
    """

    def __init__(self, config: TrackerConfig, step_rate_hz: float,
                 neutral_height_m: float) -> None:
        if not config.enabled:
            raise ParameterError('PoseTracker: rate_hz must be > 0 (0 means no tracker).')
        if config.rate_hz > step_rate_hz:
            raise ParameterError(f'tracker_rate_hz: {config.rate_hz:g} Hz is above the plant '
                                 f'step rate {step_rate_hz:g} Hz; valid: 0 < rate <= '
                                 f'{step_rate_hz:g}.')
        self.config = config
        self.every = max(1, int(round(step_rate_hz / config.rate_hz)))
        self.neutral_height_m = float(neutral_height_m)
        self._rng = np.random.default_rng([int(config.seed), TRACKER_STREAM])
        self._covariance = [0.0] * 36
        for i in range(3):
            self._covariance[7 * i] = config.noise_m ** 2
            self._covariance[7 * (i + 3)] = config.noise_rad ** 2

    def measure(self, pose: PoseVector) -> tuple[tuple[float, float, float],
                                                     tuple[float, float, float, float]]:
        """One measurement of the true ``pose`` (x, y, heave, roll, pitch, yaw) [m, rad].

        Returns
        -------
        position, quaternion
            Measured ``p`` in the world frame (absolute z) [m] and orientation ``(x, y, z, w)``.
            Six normal draws per call (three position, three rotation), always: the stream
            does not depend on which noises are zero.
        """
        from stewart_ros.wire import quaternion_xyzw

        z = self._rng.standard_normal(6)
        c = self.config
        position = (float(pose[0]) + c.noise_m * float(z[0]),
                    float(pose[1]) + c.noise_m * float(z[1]),
                    float(pose[2]) + self.neutral_height_m + c.noise_m * float(z[2]))
        q_true = quaternion_xyzw(float(pose[3]), float(pose[4]), float(pose[5]))
        delta = (c.noise_rad * float(z[3]), c.noise_rad * float(z[4]),
                 c.noise_rad * float(z[5]))
        return position, quaternion_multiply(rotation_vector_quaternion(delta), q_true)

    def message(self, stamp_ns: int, pose: PoseVector) -> bytes:
        """``/tracker/pose`` at ``stamp_ns`` for the true ``pose``: CDR bytes (zero padding).

        One measurement (:meth:`measure`: six draws of the tracker's generator) per call, so
        the messages of a run depend on the order of the calls, one per sampled step in
        step order, on either path of the in-process engine.
        """
        from stewart_ros.wire import encode_pose_with_covariance

        position, quat = self.measure(pose)
        return encode_pose_with_covariance(stamp_ns, position, quat, self._covariance)
