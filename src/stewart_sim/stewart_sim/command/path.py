"""Paths of the platform pose for the standard command inputs: pure numpy, no rclpy.

Two kinds of segment, each a function of simulated time giving pose, pose rates and pose
accelerations (Euler-angle derivatives, the suite's convention: docs/MODEL.md):

* :class:`PointToPoint` — a ``PoseStamped`` set-point: the straight line in pose coordinates
  from a pose at rest to the target, timed by the time-optimal rest-to-rest jerk-limited
  ("double S") profile :func:`double_s` of the path parameter ``s`` (0 -> 1). The limits of
  each DOF ``(v_i, a_i, j_i)`` bound ``s`` by ``v_i / |d_i|`` (``d_i`` the DOF's travel), so
  the DOF that needs longest sets the time and every DOF holds its limits (the others stay
  below theirs); all DOFs start and stop together.
* :func:`from_motion` — a set-point that arrives while the platform moves: :func:`stop`
  brings the demanded state then (pose, rate, acceleration: the demand stays continuous to the
  second derivative) to rest, each DOF by its shortest jerk-limited stop (:class:`Braking`),
  then :func:`point_to_point` goes to the target from where it stopped. Not the time-optimal
  move from a moving state (that needs a jerk-limited profile from an arbitrary state to a
  target, as Ruckig computes), and stated so.
* :class:`Spline` — a ``MultiDOFJointTrajectory``: through its points at their times,
  interpolated per interval the way ros2_control's joint_trajectory_controller does: linear
  from positions only, cubic from positions and velocities, quintic with accelerations too.
  It starts from the commanded state when it arrives (position, rate, acceleration), so the
  demand is continuous into its first point.

:func:`check_segment` samples a segment and raises :class:`PathRefusedError` (naming the time
and the leg or DOF) when a leg leaves its stroke or a DOF exceeds its velocity or
acceleration limit: a refused command is never started.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stewart_model import DOF_NAMES, Platform, StewartError, check_workspace

__all__ = ['PathLimits', 'DoubleS', 'double_s', 'PointToPoint', 'point_to_point', 'Spline',
           'spline', 'Braking', 'stop', 'from_motion', 'Segment', 'PathRefusedError',
           'check_segment']

Array = NDArray[np.float64]
Triple = Tuple[Array, Array, Array]


class PathRefusedError(StewartError):
    """A command leaves the workspace or breaks a limit; the message says where and why."""


@dataclass(frozen=True)
class PathLimits:
    """Per-DOF limits (x, y, z, roll, pitch, yaw), each 6 positive values.

    Attributes
    ----------
    velocity : tuple of float
        [m/s, rad/s].
    acceleration : tuple of float
        [m/s^2, rad/s^2].
    jerk : tuple of float
        [m/s^3, rad/s^3].
    """

    velocity: Tuple[float, ...]
    acceleration: Tuple[float, ...]
    jerk: Tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ('velocity', 'acceleration', 'jerk'):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (6,) or not (np.all(np.isfinite(v)) and np.all(v > 0)):
                raise ValueError(f'PathLimits.{name}: 6 finite values > 0, got '
                                 f'{list(getattr(self, name))}')


@dataclass(frozen=True)
class DoubleS:
    """Time-optimal rest-to-rest profile of ``s`` from 0 to 1 (seven phases of constant jerk).

    Attributes
    ----------
    jerk_time_s : float
        Duration of each of the four jerk phases ``T_j`` [s].
    accel_time_s : float
        Duration of the acceleration (and of the deceleration) ``T_a >= 2 T_j`` [s].
    cruise_time_s : float
        Duration at the peak rate ``T_v >= 0`` [s].
    jerk : float
        Jerk of ``s`` [1/s^3].
    """

    jerk_time_s: float
    accel_time_s: float
    cruise_time_s: float
    jerk: float

    @property
    def duration_s(self) -> float:
        """Total duration ``2 T_a + T_v`` [s]."""
        return 2.0 * self.accel_time_s + self.cruise_time_s

    @cached_property
    def _phases(self) -> Tuple[Array, Array, Array]:
        """Start times, jerks and start states (s, s', s'') of the seven phases."""
        tj, ta, tv, j = self.jerk_time_s, self.accel_time_s, self.cruise_time_s, self.jerk
        durations = np.array([tj, ta - 2 * tj, tj, tv, tj, ta - 2 * tj, tj])
        jerks = np.array([j, 0.0, -j, 0.0, -j, 0.0, j])
        starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        state = np.zeros((7, 3))
        for k in range(6):
            s, v, a = state[k]
            d, jk = durations[k], jerks[k]
            state[k + 1] = (s + v * d + a * d * d / 2 + jk * d ** 3 / 6,
                            v + a * d + jk * d * d / 2, a + jk * d)
        return starts, jerks, state

    def sample(self, t_s: ArrayLike) -> Tuple[Array, Array, Array, Array]:
        """``s, s', s'', s'''`` at times ``t_s`` [s] (held at 0 before, 1 after)."""
        t = np.asarray(t_s, dtype=float)
        starts, jerks, state = self._phases
        tc = np.clip(t, 0.0, self.duration_s)
        k = np.clip(np.searchsorted(starts, tc, side='right') - 1, 0, 6)
        d = tc - starts[k]
        s0, v0, a0 = state[k, 0], state[k, 1], state[k, 2]
        jk = jerks[k]
        # Clipped: near the end the cubic rounds a few ulp above 1 (v=2, a=8, j=28.97: 1+1.1e-15
        # just before the end, then 1 exactly after it), and s never leaves [0, 1].
        s = np.clip(s0 + v0 * d + a0 * d * d / 2 + jk * d ** 3 / 6, 0.0, 1.0)
        v = v0 + a0 * d + jk * d * d / 2
        a = a0 + jk * d
        outside = (t <= 0.0) | (t >= self.duration_s)
        after = t >= self.duration_s
        return (np.where(after, 1.0, np.where(t <= 0.0, 0.0, s)),
                np.where(outside, 0.0, v), np.where(outside, 0.0, a), np.where(outside, 0.0, jk))


def double_s(v_max: float, a_max: float, j_max: float) -> DoubleS:
    """Return the time-optimal rest-to-rest ``s`` (0 -> 1) under ``v, a, j`` limits.

    The three cases of the classic construction (Biagiotti & Melchiorri, *Trajectory Planning
    for Automatic Machines and Robots*, sec. 3.4): the peak rate is reached (cruise), else the
    peak acceleration is reached, else neither (triangular acceleration).
    """
    if not all(math.isfinite(x) and x > 0 for x in (v_max, a_max, j_max)):
        raise ValueError(f'double_s: limits must be finite and > 0, got {v_max}, {a_max}, '
                         f'{j_max}')
    tj = a_max / j_max if v_max * j_max >= a_max * a_max else math.sqrt(v_max / j_max)
    ta = tj + v_max / (j_max * tj)             # = 2 tj when a_max is not reached
    tv = 1.0 / v_max - ta
    if tv >= 0.0:
        return DoubleS(tj, ta, tv, j_max)
    # The peak rate is not reached: no cruise.
    if 1.0 >= 2.0 * a_max ** 3 / j_max ** 2:
        tj = a_max / j_max
        ta = 0.5 * (tj + math.sqrt(tj * tj + 4.0 / a_max))
    else:
        tj = (1.0 / (2.0 * j_max)) ** (1.0 / 3.0)
        ta = 2.0 * tj
    return DoubleS(tj, ta, 0.0, j_max)


class Segment:
    """A piece of the demand in simulated time: ``start_s``, ``end_s``, ``end_pose``."""

    start_s: float
    end_s: float
    end_pose: Array

    def pose_derivatives(self, t_s: ArrayLike) -> Triple:
        """Pose, pose rates, pose accelerations at times ``t_s``, shape ``t_s.shape + (6,)``."""
        raise NotImplementedError


@dataclass(frozen=True, eq=False)
class PointToPoint(Segment):
    """Straight line in pose coordinates, timed by a :class:`DoubleS` (module docstring)."""

    start_pose: Array
    goal_pose: Array
    start_s: float
    shape: DoubleS

    @property
    def end_s(self) -> float:  # type: ignore[override]
        return self.start_s + self.shape.duration_s

    @property
    def end_pose(self) -> Array:  # type: ignore[override]
        return self.goal_pose

    def pose_derivatives(self, t_s: ArrayLike) -> Triple:
        s, ds, dds, _ = self.shape.sample(np.asarray(t_s, dtype=float) - self.start_s)
        travel = self.goal_pose - self.start_pose
        pose = self.start_pose + s[..., None] * travel
        pose = np.where((s >= 1.0)[..., None], self.goal_pose, pose)
        return pose, ds[..., None] * travel, dds[..., None] * travel


def point_to_point(start_pose: ArrayLike, goal_pose: ArrayLike, start_s: float,
                   limits: PathLimits) -> PointToPoint:
    """Plan the time-optimal jerk-limited straight move from ``start_pose`` (at rest).

    A DOF that does not move sets no bound; a goal equal to the start gives a zero-length
    segment.
    """
    p0, p1 = np.asarray(start_pose, dtype=float), np.asarray(goal_pose, dtype=float)
    travel = np.abs(p1 - p0)
    moving = travel > 0.0
    if not moving.any():
        return PointToPoint(p0, p1, float(start_s), DoubleS(0.0, 0.0, 0.0, 0.0))
    bound = {name: float(np.min(np.asarray(getattr(limits, name))[moving] / travel[moving]))
             for name in ('velocity', 'acceleration', 'jerk')}
    return PointToPoint(p0, p1, float(start_s),
                        double_s(bound['velocity'], bound['acceleration'], bound['jerk']))


def _boundary_rows(order: int, tau: float, degree: int) -> Array:
    """Rows of ``d^k/dt^k sum c_i t^i`` at ``tau`` for k < order."""
    rows = np.zeros((order, degree + 1))
    for k in range(order):
        for i in range(k, degree + 1):
            rows[k, i] = math.factorial(i) / math.factorial(i - k) * tau ** (i - k)
    return rows


@dataclass(frozen=True, eq=False)
class Spline(Segment):
    """Piecewise polynomial through knots (module docstring); ``coefficients`` (n-1, deg+1, 6)."""

    knots_s: Array
    coefficients: Array

    @property
    def start_s(self) -> float:  # type: ignore[override]
        return float(self.knots_s[0])

    @property
    def end_s(self) -> float:  # type: ignore[override]
        return float(self.knots_s[-1])

    @property
    def end_pose(self) -> Array:  # type: ignore[override]
        return self.pose_derivatives(np.array([self.end_s]))[0][0]

    def pose_derivatives(self, t_s: ArrayLike) -> Triple:
        t = np.clip(np.asarray(t_s, dtype=float), self.knots_s[0], self.knots_s[-1])
        k = np.clip(np.searchsorted(self.knots_s, t, side='right') - 1, 0,
                    len(self.knots_s) - 2)
        tau = (t - self.knots_s[k])[..., None]
        c = self.coefficients[k]                       # t.shape + (deg+1, 6)
        degree = c.shape[-2] - 1
        out = []
        for d in range(3):
            value = np.zeros(t.shape + (6,))
            for i in range(d, degree + 1):
                value += (math.factorial(i) / math.factorial(i - d)) * c[..., i, :] * \
                    tau ** (i - d)
            out.append(value)
        held = (np.asarray(t_s, dtype=float) >= self.knots_s[-1])[..., None]
        return out[0], np.where(held, 0.0, out[1]), np.where(held, 0.0, out[2])


def spline(knots_s: ArrayLike, poses: ArrayLike, rates: Optional[ArrayLike] = None,
           accels: Optional[ArrayLike] = None) -> Spline:
    """Interpolate ``poses`` (n, 6) at increasing ``knots_s`` (n >= 2) [s].

    Linear with poses only, cubic with ``rates`` (n, 6), quintic with ``accels`` as well (the
    joint_trajectory_controller's rule); each interval matches the given derivatives at both
    ends.
    """
    t = np.asarray(knots_s, dtype=float)
    p = np.asarray(poses, dtype=float)
    if t.ndim != 1 or len(t) < 2 or p.shape != (len(t), 6) or np.any(np.diff(t) <= 0):
        raise ValueError(f'spline: need n >= 2 increasing knots and (n, 6) poses, got '
                         f'{t.shape} knots, {p.shape} poses')
    given = [p] + [np.asarray(x, dtype=float) for x in (rates, accels) if x is not None]
    if accels is not None and rates is None:
        raise ValueError('spline: accelerations need velocities')
    order = len(given)                                  # 1, 2 or 3 conditions per end
    degree = 2 * order - 1
    coeffs = np.empty((len(t) - 1, degree + 1, 6))
    for k in range(len(t) - 1):
        h = t[k + 1] - t[k]
        m = np.vstack([_boundary_rows(order, 0.0, degree), _boundary_rows(order, h, degree)])
        b = np.vstack([np.stack([g[k] for g in given]), np.stack([g[k + 1] for g in given])])
        coeffs[k] = np.linalg.solve(m, b)
    return Spline(t, coeffs)


@dataclass(frozen=True, eq=False)
class Braking(Segment):
    """Each DOF from a moving state to rest by three constant-jerk phases (:func:`stop`).

    Attributes
    ----------
    start_s : float
        Start time [s].
    durations_s : ndarray (3, 6)
        Duration of each phase, per DOF [s] (a DOF at rest after its last one).
    jerks : ndarray (3, 6)
        Jerk of each phase, per DOF [m/s^3, rad/s^3].
    states : ndarray (4, 3, 6)
        Pose, rate and acceleration at the start of each phase and at the end, per DOF.
    """

    start_s: float
    durations_s: Array
    jerks: Array
    states: Array

    @property
    def end_s(self) -> float:  # type: ignore[override]
        return self.start_s + float(np.max(self.durations_s.sum(axis=0)))

    @property
    def end_pose(self) -> Array:  # type: ignore[override]
        return self.states[3, 0]

    def pose_derivatives(self, t_s: ArrayLike) -> Triple:
        t = np.asarray(t_s, dtype=float)[..., None]
        tau = t - self.start_s                                            # t.shape + (6,)
        starts = np.vstack([np.zeros(6), np.cumsum(self.durations_s, axis=0)])   # (4, 6)
        k = np.clip((tau[..., None, :] >= starts[:3]).sum(axis=-2) - 1, 0, 2)
        dof = np.arange(6)
        d = np.clip(tau - starts[k, dof], 0.0, None)
        p0, v0, a0 = (self.states[k, i, dof] for i in range(3))
        j = self.jerks[k, dof]
        end = t >= self.start_s + self.durations_s.sum(axis=0)   # as end_s, bit for bit
        pose = np.where(end, self.states[3, 0], p0 + v0 * d + a0 * d * d / 2 + j * d ** 3 / 6)
        rate = np.where(end, 0.0, v0 + a0 * d + j * d * d / 2)
        acc = np.where(end, 0.0, a0 + j * d)
        return pose, rate, acc


def _stop_phases(v0: float, a0: float, a_max: float, j_max: float) -> Tuple[Array, Array]:
    """Durations and jerks of the shortest stop of one DOF from ``(v0, a0)`` to rest.

    Bang-bang jerk (the braking step of online trajectory generators such as Ruckig): the
    acceleration goes with jerk ``-J`` to ``a_m``, holds there, returns to 0 with ``+J`` as
    the rate reaches 0; directions as the rate left after taking ``a0`` out directly,
    ``v0 + a0 |a0| / (2 J)``. From ``v0 + a0^2/(2J) - a_m^2/J + a_m t2 = 0``: ``t2 = 0`` and
    ``a_m = -sqrt(J v0 + a0^2/2)`` when that is within ``A``, else ``a_m = -A`` and ``t2``
    covers the rest.
    """
    v_left = v0 + a0 * abs(a0) / (2.0 * j_max)
    if v_left == 0.0:                                # taking a0 out stops it
        return (np.array([0.0, 0.0, abs(a0) / j_max]),
                np.array([0.0, 0.0, -math.copysign(j_max, a0) if a0 else 0.0]))
    sign = math.copysign(1.0, v_left)
    v, a = sign * v0, sign * a0
    a_m = -math.sqrt(j_max * v + a * a / 2.0)
    t2 = 0.0
    if a_m < -a_max:
        a_m = -a_max
        t2 = (v + a * a / (2.0 * j_max) - a_max * a_max / j_max) / a_max
    return (np.array([(a - a_m) / j_max, t2, -a_m / j_max]),
            sign * np.array([-j_max, 0.0, j_max]))


def stop(pose: ArrayLike, rate: ArrayLike, accel: ArrayLike, start_s: float,
         limits: PathLimits) -> Braking:
    """Bring a moving state at ``start_s`` [s] to rest, each DOF by its shortest stop.

    ``pose``, ``rate``, ``accel``: the demanded pose, pose rates and pose accelerations then (6
    each). Each DOF brakes under its acceleration and jerk limits (:func:`_stop_phases`) and
    is held where it stops until the slowest has stopped; the velocity limit is checked with
    the segment (:func:`check_segment`).
    """
    p0, v0, a0 = (np.asarray(x, dtype=float) for x in (pose, rate, accel))
    durations, jerks = np.zeros((3, 6)), np.zeros((3, 6))
    for i in range(6):
        durations[:, i], jerks[:, i] = _stop_phases(float(v0[i]), float(a0[i]),
                                                    float(limits.acceleration[i]),
                                                    float(limits.jerk[i]))
    states = np.zeros((4, 3, 6))
    states[0] = p0, v0, a0
    for k in range(3):
        p, v, a = states[k]
        d, j = durations[k], jerks[k]
        states[k + 1] = (p + v * d + a * d * d / 2 + j * d ** 3 / 6, v + a * d + j * d * d / 2,
                         a + j * d)
    states[3, 1:] = 0.0                               # at rest (rounding of the last phase)
    return Braking(float(start_s), durations, jerks, states)


def from_motion(pose: ArrayLike, rate: ArrayLike, accel: ArrayLike, goal_pose: ArrayLike,
                start_s: float, limits: PathLimits) -> Tuple[Braking, PointToPoint]:
    """Plan a move to ``goal_pose`` from a moving state at ``start_s`` [s]: stop, then go.

    :func:`stop` brings the motion under way to rest (it does not go on to a superseded goal),
    then :func:`point_to_point` moves there from where it stopped, time-optimally.
    """
    braking = stop(pose, rate, accel, start_s, limits)
    return braking, point_to_point(braking.end_pose, goal_pose, braking.end_s, limits)


def check_segment(platform: Platform, segment: Segment, limits: PathLimits,
                  margin_m: float = 0.0, rate_hz: float = 1000.0) -> None:
    """Refuse a segment that leaves the stroke or breaks a velocity/acceleration limit.

    Samples at ``rate_hz`` from start to end (both included).

    Raises
    ------
    PathRefusedError
        Names the first violating time, and the leg (stroke) or DOF (limit).
    """
    n = max(2, int(math.ceil((segment.end_s - segment.start_s) * rate_hz)) + 1)
    t = np.linspace(segment.start_s, segment.end_s, n)
    pose, rate, acc = segment.pose_derivatives(t)
    rep = check_workspace(platform, pose, margin_m)
    if rep.first_violation is not None:
        k, leg = rep.first_violation
        length = rep.lengths_m.reshape(-1, 6)[k, leg]
        raise PathRefusedError(
            f'out of the workspace at t = {t[k]:.3f} s: leg {leg + 1} actuated length '
            f'{length:.4f} m outside [{rep.lower_limit_m:.4f}, {rep.upper_limit_m:.4f}] m')
    tol = 1e-9
    for name, values in (('velocity', rate), ('acceleration', acc)):
        lim = np.asarray(getattr(limits, name))
        over = np.abs(values) > lim * (1 + tol) + tol
        if over.any():
            k, dof = np.argwhere(over)[0]
            raise PathRefusedError(
                f'{DOF_NAMES[dof]} {name} {values[k, dof]:.4g} over its limit {lim[dof]:.4g} '
                f'at t = {t[k]:.3f} s')
