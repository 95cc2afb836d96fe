"""The trajectory's side of the ROS contract, without a node.

Shared by the trajectory node (DDS engine) and the in-process engine.

The demand is a pure function of simulated time, so in lockstep :class:`TrajectoryIO`
publishes it *ahead*: on the ``/clock`` tick of step k it publishes the demands of every step
up to ``k + lookahead_steps`` (and never beyond ``end_step``), each stamped with its step's
time. The controller then finds the demand of a step already there when the plant's LegState
arrives, and the trajectory is off the plant <-> controller critical path.

Demands are sampled from the profile in blocks of :data:`BLOCK_STEPS` steps aligned at the
episode's first step, whichever engine asks and whenever: the bytes of a demand never depend
on the timing of the request (a vectorised sample can round differently from a scalar one, so
both engines use the same blocks).

Profile time ``t = 0`` is the first tick of an episode; a tick earlier than the last one
starts a new episode (a plant reset). ``/trajectory/status`` reports the profile time of the
newest demand published: on every state change (WAITING -> RUNNING -> DONE) and every
``status_period_s`` of profile time while RUNNING.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, List, NamedTuple, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from stewart_interfaces.msg import TrajectoryStatus
from stewart_ros import wire
from stewart_ros.topics import TOPIC_DEMAND, TOPIC_TRAJECTORY_STATUS, TickGuard
from stewart_sim.trajectory.profiles import Profile

__all__ = ['TrajectoryIO', 'TrajectoryIOConfig', 'DemandRows', 'demand_block_due', 'BLOCK_STEPS',
           'Outputs']

Outputs = List[Tuple[str, bytes]]
Log = Callable[[str, str], None]
BLOCK_STEPS = 100     # demands sampled per profile evaluation (0.1 s at 1 kHz)


def demand_block_due(reach_step: int, tick_step: int, lookahead_steps: int,
                     tick_interval: int) -> bool:
    """Lockstep with demand blocks: whether the tick of ``tick_step`` sends the held demands.

    The controller has the demands through ``reach_step``. They must cover the next tick's
    step (``tick_interval`` after this one; 0 before a second tick: sent at once) whose
    LegState may arrive with the tick; sent when fewer than half the look-ahead remain, so a
    block carries about half of it (a block every few ticks, not one per tick).
    """
    if tick_interval <= 0:
        return True
    return reach_step - tick_step < max(-(-lookahead_steps // 2), tick_interval)


class DemandRows(NamedTuple):
    """The demands of one tick, encoded: steps ``first ..``, stamps [ns], CDR rows, statuses."""

    first: int
    stamps_ns: NDArray[np.int64]
    rows: NDArray[np.uint8]
    statuses: Outputs


@dataclass(frozen=True)
class TrajectoryIOConfig:
    """Stepping of the stream.

    Attributes
    ----------
    profile_name : str
        Reported in the status.
    dt_ns : int
        Step of the plant (ns): demands are stamped ``k * dt``.
    lookahead_steps : int
        Lockstep: demands published ahead of the newest tick (>= 0).
    status_period_ns : int
        Status period in profile time while RUNNING (ns).
    end_step : int
        Lockstep: the last step a demand is published for (0 = none).
    """

    profile_name: str
    dt_ns: int
    lookahead_steps: int
    status_period_ns: int
    end_step: int = 0


class TrajectoryIO:
    """Demand messages of a checked profile (module docstring)."""

    def __init__(self, profile: Optional[Profile], neutral_height_m: float,
                 config: TrajectoryIOConfig, log: Log, refused_reason: str = '') -> None:
        self.profile = profile
        self.config = config
        self._log = log
        self._z0 = neutral_height_m
        #: z_p0 [m] the demands' absolute heights are taken from.
        self.neutral_height_m = neutral_height_m
        self.state = (TrajectoryStatus.STATE_WAITING if profile is not None
                      else TrajectoryStatus.STATE_REFUSED)
        self.message = refused_reason
        self._duration_ns = (int(round(profile.duration_s * 1e9)) if profile is not None
                             else 0)
        self._start_step: Optional[int] = None      # first step of the episode
        self._next_step = 0                         # next step without a published demand
        self._last_tick: Optional[int] = None
        self._next_status_ns = 0
        self._block = -1
        self._block_data: Tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.elapsed_ns = 0
        self._ticks = TickGuard(config.dt_ns, log)
        #: Topics not to build (the in-process engine skips what its bag does not record).
        self.skip: frozenset[str] = frozenset()

    # -- status -------------------------------------------------------------------------------
    @property
    def last_step(self) -> int:
        """Step of the newest demand published (-1 before the first)."""
        return self._next_step - 1

    @property
    def refused_ticks(self) -> int:
        """``/clock`` ticks ignored (:class:`stewart_ros.names.TickGuard`)."""
        return self._ticks.refused

    @property
    def last_tick_ns(self) -> Optional[int]:
        """Time of the newest tick handled [ns] (None before the first)."""
        return self._last_tick

    @property
    def finished(self) -> bool:
        """Lockstep: the demand of the end step has been published."""
        return bool(self.config.end_step) and self.last_step >= self.config.end_step

    def status(self, stamp_ns: int = 0) -> bytes:
        """``/trajectory/status`` now."""
        p = self.profile
        return wire.encode_trajectory_status(
            stamp_ns, self.config.profile_name, self.state,
            float(min(self.elapsed_ns * 1e-9, p.duration_s) if p else 0.0),
            float(p.duration_s) if p else 0.0, self.message)

    # -- sampling -----------------------------------------------------------------------------
    def _sample(self, step: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        assert self.profile is not None and self._start_step is not None
        rel = step - self._start_step
        block = rel // BLOCK_STEPS
        if block != self._block:
            first = block * BLOCK_STEPS
            rel_ns = (np.arange(first, first + BLOCK_STEPS, dtype=np.int64)
                      * self.config.dt_ns)
            t_s = np.minimum(rel_ns * 1e-9, self.profile.duration_s)
            self._block, self._block_data = block, self.profile.sample(t_s)
        assert self._block_data is not None
        i = rel - block * BLOCK_STEPS
        pose, twist, accel = self._block_data
        return pose[i], twist[i], accel[i]

    def demand(self, step: int) -> Outputs:
        """Encode the demand of ``step`` (and a status if its state or period says so)."""
        stamp_ns = step * self.config.dt_ns
        pose, twist, accel = self._sample(step)
        out: Outputs = [(TOPIC_DEMAND, wire.encode_motion(stamp_ns, pose, twist, accel,
                                                          self._z0))]
        return out + self._status_at(step)

    def _status_at(self, step: int) -> Outputs:
        """Advance the state to the demand of ``step``; the status it publishes, if any."""
        assert self._start_step is not None
        stamp_ns = step * self.config.dt_ns
        out: Outputs = []
        self.elapsed_ns = (step - self._start_step) * self.config.dt_ns
        state = (TrajectoryStatus.STATE_DONE if self.elapsed_ns >= self._duration_ns
                 else TrajectoryStatus.STATE_RUNNING)
        if state != self.state:
            self.state = state
            if state == TrajectoryStatus.STATE_DONE:
                self._log('info', f'profile done at t = {self.elapsed_ns * 1e-9:.3f} s; '
                          'holding the final demand.')
            if TOPIC_TRAJECTORY_STATUS not in self.skip:
                out.append((TOPIC_TRAJECTORY_STATUS, self.status(stamp_ns)))
            self._next_status_ns = self.elapsed_ns + self.config.status_period_ns
        elif state == TrajectoryStatus.STATE_RUNNING and \
                self.elapsed_ns >= self._next_status_ns:
            if TOPIC_TRAJECTORY_STATUS not in self.skip:
                out.append((TOPIC_TRAJECTORY_STATUS, self.status(stamp_ns)))
            self._next_status_ns = self.elapsed_ns + self.config.status_period_ns
        return out

    def _next_status_step(self, first: int, last: int) -> int:
        """Return the first step in ``[first, last]`` that changes the state or is due a status.

        (:meth:`_status_at` does something there but count), else ``last + 1``.
        """
        assert self._start_step is not None
        dt = self.config.dt_ns
        if self.state == TrajectoryStatus.STATE_WAITING:
            return first
        if self.state == TrajectoryStatus.STATE_DONE:
            return last + 1
        done = self._start_step - (-self._duration_ns // dt)      # first step elapsed >= duration
        due = self._start_step - (-self._next_status_ns // dt)    # first step of the period
        return min(max(first, min(done, due)), last + 1)

    def demand_block(self, horizon: int) -> Tuple[int, np.ndarray, np.ndarray, np.ndarray,
                                                    Outputs]:
        """Lockstep, a block at a time: the demands :meth:`on_tick` publishes up to ``horizon``.

        Returns ``(first step, pose, twist, accel, statuses)``: the demands of steps ``first ..
        first + n - 1`` as ``(n, 6)`` arrays, sampled as :meth:`demand` samples them (the same
        blocks), for the caller to encode (``wire.motion_rows``: the bytes of
        :meth:`demand`); and the statuses :meth:`demand` would publish among them, with the
        same state, period and log afterwards. A tick must have started the episode
        (:meth:`take_tick`).
        """
        assert self.profile is not None and self._start_step is not None
        if self.config.end_step:
            horizon = min(horizon, self.config.end_step)
        first = self._next_step
        n = max(horizon - first + 1, 0)
        pose, twist, accel = (np.empty((n, 6)) for _ in range(3))
        k = first
        while k <= horizon:           # one profile block at a time, as _sample takes them
            self._sample(k)
            end = min(horizon, self._start_step + (self._block + 1) * BLOCK_STEPS - 1)
            i0 = k - self._start_step - self._block * BLOCK_STEPS
            assert self._block_data is not None
            for dst, src in zip((pose, twist, accel), self._block_data):
                dst[k - first:end - first + 1] = src[i0:i0 + end - k + 1]
            k = end + 1
        statuses: Outputs = []
        k = self._next_status_step(first, horizon)
        while k <= horizon:
            statuses += self._status_at(k)
            k = self._next_status_step(k + 1, horizon)
        if n:
            self.elapsed_ns = (horizon - self._start_step) * self.config.dt_ns
        self._next_step = max(self._next_step, horizon + 1)
        return first, pose, twist, accel, statuses

    # -- lockstep -----------------------------------------------------------------------------
    def on_tick(self, stamp_ns: int) -> Outputs:
        """Handle a ``/clock`` tick: publish every demand up to the look-ahead horizon."""
        horizon = self._tick_horizon(stamp_ns)
        out: Outputs = []
        while horizon is not None and self._next_step <= horizon:
            out += self.demand(self._next_step)
            self._next_step += 1
        return out

    def on_tick_rows(self, stamp_ns: int) -> DemandRows:
        """Handle a ``/clock`` tick as :meth:`on_tick`, the demands encoded at once as rows.

        Row ``i`` of the result holds the bytes :meth:`on_tick` gives for step ``first + i``
        (``wire.motion_rows``), the statuses those of its steps (the same state afterwards).
        """
        horizon = self._tick_horizon(stamp_ns)
        if horizon is None or horizon < self._next_step:
            return DemandRows(self._next_step, np.zeros(0, np.int64),
                              np.zeros((0, 0), np.uint8), [])
        first, pose, twist, accel, statuses = self.demand_block(horizon)
        stamps = (first + np.arange(len(pose), dtype=np.int64)) * self.config.dt_ns
        return DemandRows(first, stamps, wire.motion_rows(stamps, pose, twist, accel, self._z0),
                          statuses)

    def _tick_horizon(self, stamp_ns: int) -> Optional[int]:
        """Take a tick unless refused; the last step to publish through (None: nothing)."""
        if self.profile is None:
            return None
        going_on = self._start_step is not None and stamp_ns >= (self._last_tick or 0)
        if self._ticks.refuses(stamp_ns, self._next_step if going_on else None):
            return None
        horizon = self.take_tick(stamp_ns) + self.config.lookahead_steps
        if self.config.end_step:
            horizon = min(horizon, self.config.end_step)
        return horizon

    def take_tick(self, stamp_ns: int) -> int:
        """Take a ``/clock`` tick (a new episode when it goes back); return its step.

        :meth:`on_tick` then publishes; a caller of :meth:`demand_block` calls this alone.
        """
        dt = self.config.dt_ns
        step = int(round(stamp_ns / dt))
        if self._start_step is None or (self._last_tick is not None
                                        and stamp_ns < self._last_tick):
            if self._start_step is not None:
                self._log('info', f'clock went back to {stamp_ns * 1e-9:.6f} s: the profile '
                          'restarts (new episode).')
            self._start_step, self._next_step, self._block = step, step, -1
            self.state = TrajectoryStatus.STATE_WAITING
            self._next_status_ns = 0
        self._last_tick = stamp_ns
        return step

    # -- realtime -----------------------------------------------------------------------------
    def on_realtime_time(self, stamp_ns: int) -> Outputs:
        """Handle a realtime timer tick at ``stamp_ns``: sample the demand for that time."""
        if self.profile is None:
            return []
        if self._start_step is None or (self._last_tick is not None
                                        and stamp_ns < self._last_tick):
            self._start_step, self._block = 0, -1
            self._t0_ns = stamp_ns
            self.state = TrajectoryStatus.STATE_WAITING
            self._next_status_ns = 0
        self._last_tick = stamp_ns
        elapsed_ns = stamp_ns - self._t0_ns
        if elapsed_ns % self.config.dt_ns == 0:
            # A plant tick (on the step grid): from a block sampled at once, as lockstep does.
            # One sample at a time cost 275 us of the 1 ms step on this machine, 4 us so.
            pose, twist, accel = self._sample(elapsed_ns // self.config.dt_ns)
        else:
            pose, twist, accel = self.profile.sample(min(elapsed_ns * 1e-9,
                                                         self.profile.duration_s))
        out: Outputs = [(TOPIC_DEMAND, wire.encode_motion(stamp_ns, pose, twist, accel,
                                                          self._z0))]
        self.elapsed_ns = elapsed_ns
        state = (TrajectoryStatus.STATE_DONE if elapsed_ns >= self._duration_ns
                 else TrajectoryStatus.STATE_RUNNING)
        if state != self.state or (state == TrajectoryStatus.STATE_RUNNING
                                   and elapsed_ns >= self._next_status_ns):
            self.state = state
            out.append((TOPIC_TRAJECTORY_STATUS, self.status(stamp_ns)))
            self._next_status_ns = elapsed_ns + self.config.status_period_ns
        return out
