"""The controller's side of the ROS contract, without a node.

Shared by the controller node (DDS engine) and the in-process engine.

:class:`ControllerIO` wraps :class:`stewart_control.controller.Controller`: it takes demand and
LegState bytes, runs one control step when the step's inputs are there, and returns the
messages to publish as ``(topic, CDR bytes)`` pairs in publication order:

* every step: ``/legs/currents``;
* every ``monitor_every`` steps: ``/controller/pose_estimate`` and ``/legs/demand_joint_states``;
* ``/controller/status`` on events (episode starts and ends of the core, a change of the
  saturated legs), and in lockstep every ``status_every`` steps of simulated time.

Lockstep: the command of step k (LegState stamped ``t_k``) is computed once both the LegState
and the demand stamped ``t_k`` are there, in whichever order they arrive — so the output is
the same whatever the transport does. There is no timeout and no "latest demand" fallback:
a late demand is waited for (:attr:`waiting_for_demand_ns` tells the node what to report).
Realtime: a command on every LegState with the latest demand (zero-order hold). While the
LegState stream is stale the node asks for commands without feedback (:meth:`on_realtime_stale`)
stamped with the estimated plant time; the core's clock is kept monotonic across such a gap
(an offset), so a resumed LegState stream is not mistaken for a plant reset. A plant reset is a
LegState stamp earlier than the previous *LegState's* (not the previous command's): then the
core is reset (integrators, held demand, estimate) before the step. A demand older than the
node's ``demand_timeout_s`` is replaced (:meth:`set_demand_source`) by the last demand at rest,
or by a smooth return to the neutral pose.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Tuple

import numpy as np


from stewart_model.errors import StewartError
from stewart_model.rotations import carry_motion
from stewart_ros import wire
from stewart_ros.topics import (MAX_STAMP_NS, TOPIC_CONTROLLER_STATUS, TOPIC_CURRENTS,
                                TOPIC_DEMAND_JOINT_STATES, TOPIC_POSE_ESTIMATE)

from .controller import Controller, StepOutput

__all__ = ['ControllerIO', 'ControllerIOConfig', 'Outputs', 'LEGS_BOUNDS', 'DEMAND_BOUNDS']

Outputs = List[Tuple[str, bytes]]
Log = Callable[[str, str], None]      # (level 'info' | 'warn' | 'error', text)

# Magnitudes no real measurement or demand reaches (lengths/poses, rates, forces/accelerations):
# a finite value beyond them is refused at the boundary (non-finite ones go to the core, which
# reports them). They are orders of magnitude beyond any platform of this kind.
LEGS_BOUNDS = _LEGS_BOUNDS = (1.0e3, 1.0e3, 1.0e8)
DEMAND_BOUNDS = _DEMAND_BOUNDS = (1.0e3, 1.0e4, 1.0e6)
# The episodes of refused inputs that a valid demand / LegState ends (logged once each).
_DEMAND_EPISODES = ('bad_demand', 'absurd_demand', 'absurd')
_LEGS_EPISODES = ('bad_legs', 'absurd_legs', 'absurd')


def _plausible(bounds: Tuple[float, float, float], *arrays: np.ndarray) -> bool:
    """Return True when no finite value of ``arrays[i]`` is beyond ``bounds[i]``.

    NaN and inf pass: the core checks finiteness.
    """
    for bound, a in zip(bounds, arrays):
        for x in a.tolist():          # floats: ~1 us for a step's 18 values
            if bound < abs(x) < math.inf:
                return False
    return True


@dataclass(frozen=True)
class ControllerIOConfig:
    """Step numbering and output rates, in control steps.

    Attributes
    ----------
    dt_ns : int
        Control step (ns) = the plant's step: lockstep step ``k = round(stamp / dt)``.
    monitor_every, status_every : int
        Monitoring topics and (lockstep) periodic status every this many steps (>= 1).
    end_step : int
        The step after which the run is over (0 = none); realtime: the LegState stamped at
        or after ``end_step * dt_ns`` is the last one commanded.
    neutral_return_s : float
        Realtime: duration of the smooth return to the neutral pose when the demand stream
        stops and the node is configured to return (s).
    demand_carry_s : float
        Realtime: the newest demand is carried to the LegState's time by its velocity and
        acceleration (:func:`stewart_model.rotations.carry_motion`), by this much at most (s);
        0 = used as it is.
    """

    dt_ns: int
    monitor_every: int
    status_every: int
    end_step: int = 0
    neutral_return_s: float = 2.0
    demand_carry_s: float = 0.005


class ControllerIO:
    """Messages of the controller per control step (see the module docstring)."""

    def __init__(self, core: Controller, config: ControllerIOConfig, log: Log) -> None:
        self.core = core
        self.config = config
        self._log = log
        self._z0 = core.platform.neutral_height_m
        #: z_p0 [m] the demands' and estimates' absolute heights are taken from.
        self.neutral_height_m = self._z0
        self._demands: dict[int, wire.Motion] = {}
        self._pending: Optional[wire.Legs] = None
        self.latest_demand: Optional[wire.Motion] = None
        self.latest_demand_ns: Optional[int] = None
        # (stamp_ns, step, output of the core): the output's arrays are the core's, valid
        # until its next step.
        self.last: Optional[Tuple[int, int, StepOutput]] = None
        self.message = ''
        self._sat_any = False
        self.rejected_inputs = 0
        #: Demands refused here (malformed, absurd, failing the step), counted with the
        #: core's non-finite ones in ``ControllerStatus.rejected_demands``.
        self.rejected_demands = 0
        self._episodes: set[str] = set()
        self._last_legs_ns: Optional[int] = None   # stamp of the newest LegState
        self._core_offset_ns = 0                   # realtime: core clock - LegState clock
        self._core_last_ns: Optional[int] = None   # time of the core's last step
        self.realtime_finished = False
        # Realtime demand source: 'stream' (the latest demand), 'hold' (the last one at
        # rest) or 'neutral' (a smooth return to the neutral pose from the last one).
        self.demand_source = 'stream'
        self._return_from: Optional[np.ndarray] = None
        #: Realtime: the demand pose the last stream step used (the newest demand, carried);
        #: None before the first.
        self.carried_pose: Optional[np.ndarray] = None
        self._return_t0_ns = 0
        #: Topics not to build (the in-process engine skips what its bag does not record).
        self.skip: frozenset[str] = frozenset()

    # -- state --------------------------------------------------------------------------------
    @property
    def waiting_for_demand_ns(self) -> Optional[int]:
        """Stamp of the LegState that waits for its demand (lockstep), else None."""
        return self._pending.stamp_ns if self._pending is not None else None

    @property
    def last_step(self) -> int:
        """Step of the last command computed (-1 before the first)."""
        return self.last[1] if self.last is not None else -1

    @property
    def saturated_any(self) -> bool:
        """A leg was saturated in the last step (a change publishes a status)."""
        return self._sat_any

    @property
    def finished(self) -> bool:
        """Lockstep: the command of the end step has been computed."""
        return bool(self.config.end_step) and self.last_step >= self.config.end_step

    def _once(self, key: str, text: str, level: str = 'warn') -> bool:
        self.message = text
        if key in self._episodes:
            return False
        self._episodes.add(key)
        self._log(level, text)
        return True

    def _end(self, keys: Tuple[str, ...], what: str) -> Outputs:
        """End the episodes ``keys`` (a valid input again); the status that says so, if any."""
        if self._episodes.isdisjoint(keys):
            return []
        self._episodes.difference_update(keys)
        return [(TOPIC_CONTROLLER_STATUS, self.event(f'{what} valid again', 'info'))]

    # -- outputs ------------------------------------------------------------------------------
    def status(self) -> bytes:
        """``/controller/status`` now."""
        cmd = self.last[2] if self.last is not None else None
        if cmd is None:
            return self.status_of(0, True, False, [False] * 6,
                                  int(self.core.saturation_events),
                                  int(self.core.rejected_demands))
        assert self.last is not None
        return self.status_of(self.last[0], bool(cmd.demand_valid), bool(cmd.legs_fresh),
                              cmd.saturated.tolist(), int(self.core.saturation_events),
                              int(self.core.rejected_demands))

    def status_of(self, stamp_ns: int, demand_valid: bool, legs_fresh: bool,
                  saturated: list[bool], saturation_events: int, rejected_demands: int) -> bytes:
        """``/controller/status`` of a step's outputs with the adapter's configuration and message.

        :meth:`status` for the last step; the in-process engine's block path calls it for the
        periodic statuses of the plain steps it stepped compiled.
        """
        c = self.core.config
        return wire.encode_controller_status(
            stamp_ns, c.feedforward_model, bool(c.coupling_compensation), demand_valid,
            legs_fresh, saturated, saturation_events,
            # The core's count and the adapter's (absurd demands refused at the boundary).
            rejected_demands + self.rejected_demands, self.message)

    def event(self, text: str, level: str = 'warn') -> bytes:
        """Log an event and return the status message that reports it."""
        self.message = text
        self._log(level, text)
        return self.status()

    def _outputs(self, stamp_ns: int, step: int, cmd: StepOutput, monitor: bool,
                 periodic: bool) -> Outputs:
        out: Outputs = [(TOPIC_CURRENTS, wire.encode_currents(
            stamp_ns, step, cmd.total_a, cmd.feedforward_a, cmd.feedback_a, cmd.saturated,
            cmd.demanded_length_m, cmd.demanded_velocity_m_s, cmd.demanded_force_n,
            self.core.config.feedforward_model))]
        if monitor and TOPIC_POSE_ESTIMATE not in self.skip:
            out.append((TOPIC_POSE_ESTIMATE, wire.encode_pose_estimate(
                stamp_ns, cmd.estimate_pose, self._z0, cmd.estimate_converged,
                cmd.estimate_iterations, cmd.estimate_residual_m,
                cmd.estimate_jacobian_condition)))
        if monitor and TOPIC_DEMAND_JOINT_STATES not in self.skip:
            out.append((TOPIC_DEMAND_JOINT_STATES, wire.encode_joint_state(
                stamp_ns, cmd.demanded_length_m, cmd.demanded_velocity_m_s,
                cmd.demanded_force_n)))
        status = False
        for text in cmd.events:
            self.message = text
            self._log('warn', text)
            status = True
        sat_any = bool(cmd.saturated.any())
        if sat_any != self._sat_any:
            self._sat_any = sat_any
            status = True
        if (status or (periodic and step % self.config.status_every == 0)) \
                and TOPIC_CONTROLLER_STATUS not in self.skip:
            out.append((TOPIC_CONTROLLER_STATUS, self.status()))
        return out

    # -- inputs -------------------------------------------------------------------------------
    def _decode_demand(self, data: bytes) -> Optional[wire.Motion]:
        try:
            return wire.decode_motion(data, self._z0)
        except wire.WireError as err:
            self.rejected_inputs += 1
            self.rejected_demands += 1
            self._once('bad_demand', f'malformed demand ignored: {err}', 'error')
            return None

    def _decode_legs(self, data: bytes) -> Optional[wire.Legs]:
        try:
            legs = wire.decode_leg_state(data)
            if legs.stamp_ns > MAX_STAMP_NS:
                # Its command (stamped with it, or a stale age later) would not fit a stamp.
                raise wire.WireError(f'stamped {legs.stamp_ns * 1e-9:.4g} s, beyond '
                                     f'{MAX_STAMP_NS * 1e-9:.4g} s')
            return legs
        except wire.WireError as err:
            self.rejected_inputs += 1
            self._once('bad_legs', f'malformed LegState ignored: {err}', 'error')
            return None

    def compute(self, stamp_ns: int, step: int, demand: Optional[wire.Motion],
                legs: Optional[wire.Legs], periodic: bool,
                core_ns: Optional[int] = None) -> Outputs:
        """One control step: the core's command and the messages that carry it.

        ``core_ns`` is the time the core steps at (default ``stamp_ns``; realtime keeps it
        monotonic across a stale gap).
        """
        pre: Outputs = []
        if legs is not None:
            if self._last_legs_ns is not None and stamp_ns < self._last_legs_ns:
                pre.append((TOPIC_CONTROLLER_STATUS, self.event(
                    f'LegState time went back ({self._last_legs_ns} -> {stamp_ns} ns): plant '
                    'reset, controller reset')))
                self.core.reset()
                self._core_offset_ns, self._core_last_ns = 0, None
                core_ns = stamp_ns
            self._last_legs_ns = stamp_ns
        if core_ns is None:
            core_ns = stamp_ns
        self._core_last_ns = core_ns
        demand, legs = self._screen(stamp_ns, demand, legs, pre)
        # The exact condition number of the estimate only on the steps that publish it (it is
        # in no other output).
        monitor = step % self.config.monitor_every == 0
        try:
            cmd = self._step(core_ns, demand, legs, monitor)
        except (StewartError, ArithmeticError) as err:
            cmd = self._refuse(err, stamp_ns, core_ns, demand, legs, monitor, pre)
        else:
            if self._episodes:                  # a refused input's episode ends with a valid one
                if demand is not None:
                    pre += self._end(_DEMAND_EPISODES, 'demands')
                if legs is not None:
                    pre += self._end(_LEGS_EPISODES, 'leg measurements')
        self.last = (stamp_ns, step, cmd)
        return pre + self._outputs(stamp_ns, step, cmd, monitor, periodic)

    def _screen(self, stamp_ns: int, demand: Optional[wire.Motion], legs: Optional[wire.Legs],
                pre: Outputs) -> Tuple[Optional[wire.Motion], Optional[wire.Legs]]:
        """Drop physically absurd inputs (counted; logged once per episode, status in ``pre``)."""
        if legs is not None and not _plausible(_LEGS_BOUNDS, legs.length_m, legs.velocity_m_s,
                                                legs.force_n):
            self.rejected_inputs += 1
            if self._once('absurd_legs', f'LegState stamped {stamp_ns} ns holds physically '
                          'absurd values (beyond 1e3 m, 1e3 m/s or 1e8 N): measurement ignored',
                          'error'):
                pre.append((TOPIC_CONTROLLER_STATUS, self.status()))
            legs = None
        if demand is not None and not _plausible(_DEMAND_BOUNDS, demand.pose, demand.twist,
                                                  demand.accel):
            # Counted like the core's non-finite demands (ControllerStatus.rejected_demands).
            self.rejected_inputs += 1
            self.rejected_demands += 1
            if self._once('absurd_demand', f'demand stamped {demand.stamp_ns} ns holds '
                          'physically absurd values (beyond 1e3 m or rad, 1e4 m/s, 1e6 m/s^2): '
                          'holding the last valid demand at rest', 'error'):
                pre.append((TOPIC_CONTROLLER_STATUS, self.status()))
            demand = None
        return demand, legs

    def _refuse(self, err: Exception, stamp_ns: int, core_ns: int,
                demand: Optional[wire.Motion], legs: Optional[wire.Legs], monitor: bool,
                pre: Outputs) -> StepOutput:
        """Step again without the input that failed the step; say so once per episode.

        A finite but absurd input (an acceleration of 1e308: the feedforward overflows) gets
        past the core's checks and fails the step. Never let it escape: the demand is refused
        (the held one is used), then the measurement (the last one is used).
        """
        self.rejected_inputs += 1
        text = f'input refused at t = {stamp_ns * 1e-9:.6f} s: {err}'
        try:
            cmd = self._step(core_ns, None, legs, monitor)
            text += '; holding the last valid demand at rest'
            self.rejected_demands += demand is not None
        except (StewartError, ArithmeticError):
            cmd = self._step(core_ns, None, None, monitor)
            text += '; holding the last valid demand, without this measurement'
        if self._once('absurd', text, 'error'):
            pre.append((TOPIC_CONTROLLER_STATUS, self.status()))
        return cmd

    def _step(self, core_ns: int, demand: Optional[wire.Motion], legs: Optional[wire.Legs],
              monitor: bool) -> StepOutput:
        pose = twist = accel = length_m = velocity_m_s = force_n = None
        if demand is not None:
            pose, twist, accel = demand.pose, demand.twist, demand.accel
        if legs is not None:
            length_m, velocity_m_s, force_n = legs.length_m, legs.velocity_m_s, legs.force_n
        return self.core.step_arrays(
            core_ns * 1e-9, pose, twist, accel, length_m, velocity_m_s, force_n,
            monitor=monitor and TOPIC_POSE_ESTIMATE not in self.skip)

    # -- lockstep -----------------------------------------------------------------------------
    def on_lockstep_demand(self, data: bytes,
                           decoded: Optional[wire.Motion] = None) -> Outputs:
        """Store a demand by stamp; compute the waiting step if it was this demand's.

        ``decoded``: ``wire.decode_motion(data, neutral_height_m)`` when the caller decoded
        it already (a node's executor thread, off the step's path); None: decoded here.
        """
        demand = decoded if decoded is not None else self._decode_demand(data)
        if demand is None:
            return []
        stamp_ns = demand.stamp_ns
        self._demands[stamp_ns] = demand
        self.latest_demand, self.latest_demand_ns = demand, stamp_ns
        if self._pending is not None and self._pending.stamp_ns == stamp_ns:
            return self._run_pending()
        return []

    def on_lockstep_legs(self, data: bytes) -> Outputs:
        """Take the LegState of a step; compute now if its demand is there, else wait."""
        legs = self._decode_legs(data)
        if legs is None:
            return []
        stamp_ns = legs.stamp_ns
        if self.last is not None and stamp_ns == self.last[0]:
            self._once(f'repeat{stamp_ns}', f'LegState stamped {stamp_ns} ns arrived twice; '
                       'its command was already sent', 'info')
            return []
        self._pending = legs
        if stamp_ns in self._demands:
            return self._run_pending()
        return []

    def _run_pending(self) -> Outputs:
        assert self._pending is not None
        legs = self._pending
        stamp_ns = legs.stamp_ns
        self._pending = None
        demand = self._demands.pop(stamp_ns)
        for old in [s for s in self._demands if s < stamp_ns]:
            del self._demands[old]                  # a demand that was never needed
        dt = self.config.dt_ns
        step = int(round(stamp_ns / dt))
        out: Outputs = []
        if abs(stamp_ns - step * dt) > dt // 100 and self._once(
                'grid', f'LegState stamp {stamp_ns} ns is not a multiple of the control step '
                f'({dt} ns): set control_rate_hz to the plant rate_hz'):
            out.append((TOPIC_CONTROLLER_STATUS, self.status()))
        return out + self.compute(stamp_ns, step, demand, legs, periodic=True)

    def next_output_step(self, step: int) -> int:
        """Return the first step from ``step`` on whose outputs are more than the currents.

        The pose estimate and the demand's joint states on monitor steps, the periodic status
        (events come on top). The node's compiled hops end a run at that step
        (:mod:`stewart_control.hop_loop`); :meth:`hop_outputs` gives the rest.
        """
        periods = []
        if not {TOPIC_POSE_ESTIMATE, TOPIC_DEMAND_JOINT_STATES} <= self.skip:
            periods.append(self.config.monitor_every)
        if TOPIC_CONTROLLER_STATUS not in self.skip:
            periods.append(self.config.status_every)
        if not periods:
            return step + (1 << 62)
        return min(-(-step // every) * every for every in periods)

    def after_block(self, stamp_ns: int, step: int) -> None:
        """Leave the adapter as its lockstep path leaves it after the command of ``step``.

        For the in-process engine's block path, which stepped :attr:`core` compiled through
        ``step`` (stamped ``stamp_ns``) with each step's demand and LegState, and published
        what :meth:`compute` would (no event, no change of the saturated legs, no status: the
        block path leaves those steps to this adapter). Demands stored for the steps up to
        ``step`` are dropped, as :meth:`_run_pending` drops them. A step must have run
        through :meth:`compute` before (its output record is the one the core overwrites).
        """
        assert self.last is not None, 'after_block needs a step computed by this adapter'
        out = self.last[2]          # the core's one StepOutput, now holding the block's last step
        out.events = ()
        self.last = (stamp_ns, step, out)
        self._last_legs_ns = self._core_last_ns = stamp_ns
        self._pending = None
        for old in [s for s in self._demands if s <= stamp_ns]:
            del self._demands[old]

    # -- the compiled hop (stewart_control.hop) ----------------------------------------------
    @property
    def hop_ready(self) -> bool:
        """Whether the compiled hop may take the next LegState (lockstep, ``last_step + 1``).

        Then a plain step of :meth:`on_lockstep_legs` does nothing but what :meth:`after_hop`
        does: a step was computed here (the records the hop continues), no LegState waits
        for its demand (the hop would drop it), the demand of the next step is stored here
        (``_demands``, keyed by the stamp ``(last_step + 1) * dt_ns``: after a LegState back
        in time the hop's ring may still hold a demand dropped here), no refused input's
        episode is open (a valid step would end it with a status), and not finished. The
        episodes a valid step leaves open (a repeated stamp, a stamp off the grid) change
        nothing of a plain step's outputs: they do not stop the hop.
        """
        if self.last is None or self._pending is not None or self.finished:
            return False
        if not self._episodes.isdisjoint(_DEMAND_EPISODES + _LEGS_EPISODES):
            return False
        return (self.last[1] + 1) * self.config.dt_ns in self._demands

    def after_hop(self, stamp_ns: int, step: int) -> Outputs:
        """Leave the adapter as a plain step of ``step`` (stamped ``stamp_ns``) leaves it.

        For the compiled hop, which stepped the core and published the step's
        ``/legs/currents``; returns the step's other outputs (:meth:`hop_outputs`), to
        publish after the currents. :meth:`after_block` does the rest, as for a block.
        """
        self.after_block(stamp_ns, step)
        return self.hop_outputs()

    def hop_outputs(self) -> Outputs:
        """Return the outputs of the last step after its ``/legs/currents`` (a plain step).

        Pose estimate and demand joint states on monitor steps, the periodic status on status
        steps (no events and no change of the saturated legs on a plain step): what
        :meth:`_outputs` gives after the currents. Call it before the core's next step.
        """
        assert self.last is not None, 'hop_outputs needs a step computed before'
        stamp_ns, step, cmd = self.last
        monitor = step % self.config.monitor_every == 0
        if not monitor and step % self.config.status_every:
            return []          # almost every step: nothing but the currents
        return self._outputs(stamp_ns, step, cmd, monitor, periodic=True)[1:]

    # -- realtime -----------------------------------------------------------------------------
    def on_realtime_demand(self, data: bytes) -> None:
        """Keep the latest demand (zero-order hold)."""
        demand = self._decode_demand(data)
        if demand is not None:
            self.latest_demand_ns, self.latest_demand = demand.stamp_ns, demand

    def set_demand_source(self, source: str) -> Optional[bytes]:
        """Set where the demand of a realtime step comes from.

        ``stream``, ``hold`` (the last demand at rest) or ``neutral`` (a smooth return from it
        to the neutral pose, starting now). Returns the status that reports a change (None if
        none).
        """
        if source == self.demand_source:
            return None
        self.demand_source = source
        if source == 'stream':
            self._return_from = None
            return self.event('demand stream back: following it again', 'info')
        # From the pose the stream's last step used (carried to its time).
        held = (self.carried_pose if self.carried_pose is not None
                else self.latest_demand.pose if self.latest_demand is not None else np.zeros(6))
        self._return_from = np.array(held, dtype=float)
        self._return_t0_ns = self._core_last_ns or 0
        if source == 'hold':
            return self.event('no demand within demand_timeout_s: holding the last demand at '
                              'rest')
        return self.event(f'no demand within demand_timeout_s: returning to the neutral pose '
                          f'in {self.config.neutral_return_s:g} s')

    def _realtime_demand(self, core_ns: int, stamp_ns: int) -> Optional[wire.Motion]:
        """Return the demand of the step at ``stamp_ns`` (see :meth:`set_demand_source`)."""
        if self.demand_source == 'stream':
            return self._carried(self.latest_demand, stamp_ns)
        if self.demand_source == 'hold' or self._return_from is None:
            return None                     # the core holds the last valid demand at rest
        # Quintic smoothstep from the held pose to zero: zero rate and acceleration at both
        # ends, so the return is smooth whatever the pose was.
        duration = max(self.config.neutral_return_s, 1e-3)
        u = min(max((core_ns - self._return_t0_ns) * 1e-9 / duration, 0.0), 1.0)
        s = u ** 3 * (10.0 + u * (-15.0 + 6.0 * u))
        ds = 30.0 * u ** 2 * (1.0 - u) ** 2 / duration
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / duration ** 2
        p0 = self._return_from
        return wire.Motion(core_ns, p0 * (1.0 - s), -p0 * ds, -p0 * dds)

    def _carried(self, demand: Optional[wire.Motion], stamp_ns: int) -> Optional[wire.Motion]:
        """Return ``demand`` carried to the step's time ``stamp_ns``, ``demand_carry_s`` at most.

        In realtime the demand of a step is published when the trajectory sees the plant's
        clock tick, the same instant the plant's LegState leaves: the newest demand a step
        finds is usually the step before's. Lockstep pairs each LegState with the demand of its
        own stamp; carrying the newest demand over that gap (third-order error: ~1e-9 m for
        one step of a 300 mm heave) gives realtime the same pairing (z RMS error 0.13 mm ->
        0.004 mm, as lockstep; docs/BENCHMARKS.md). A longer gap (the stream stopped) is carried
        by ``demand_carry_s`` and no farther: the demand stops there, continuous, and the
        controller's hold (``set_demand_source``) holds that pose.
        """
        if demand is None:
            return None
        gap_s = (stamp_ns - demand.stamp_ns) * 1e-9
        limit_s = self.config.demand_carry_s
        gap_s = min(max(gap_s, -limit_s), limit_s)
        if gap_s == 0.0:
            self.carried_pose = demand.pose
            return demand
        pose, twist = carry_motion(demand.pose, demand.twist, demand.accel, gap_s)
        self.carried_pose = pose
        return wire.Motion(stamp_ns, pose, twist, demand.accel)

    def on_realtime_legs(self, data: bytes, step: int) -> Tuple[Outputs, Optional[int]]:
        """Compute a command on this LegState with the latest demand; return (outputs, stamp)."""
        legs = self._decode_legs(data)
        if legs is None or self.realtime_finished:
            return [], None
        stamp_ns = legs.stamp_ns
        if self._last_legs_ns is not None and stamp_ns < self._last_legs_ns:
            step = 0
            self._core_offset_ns, self._core_last_ns = 0, None
        core_ns = stamp_ns + self._core_offset_ns
        if self._core_last_ns is not None and core_ns <= self._core_last_ns:
            # Commands without feedback ran ahead of this (late) LegState: move the core's
            # clock on by one step from there instead of back (which would reset it).
            self._core_offset_ns = self._core_last_ns + self.config.dt_ns - stamp_ns
            core_ns = stamp_ns + self._core_offset_ns
        out = self.compute(stamp_ns, step, self._realtime_demand(core_ns, stamp_ns), legs,
                           periodic=False, core_ns=core_ns)
        end = self.config.end_step * self.config.dt_ns
        if self.config.end_step and stamp_ns >= end:
            self.realtime_finished = True
        return out, stamp_ns

    def on_realtime_stale(self, age_ns: int, step: int) -> Outputs:
        """Realtime: a command without feedback, ``age_ns`` after the newest LegState.

        Stamped with the estimated plant time (the newest LegState's stamp plus the age); the
        core's time moves on monotonically, so it sees the measurement grow old.
        """
        if self.realtime_finished:
            return []
        base = self._last_legs_ns if self._last_legs_ns is not None else 0
        stamp_ns = base + max(int(age_ns), 1)
        core_ns = stamp_ns + self._core_offset_ns
        if self._core_last_ns is not None and core_ns <= self._core_last_ns:
            core_ns = self._core_last_ns + 1
        return self.compute(stamp_ns, step, self._realtime_demand(core_ns, stamp_ns), None,
                            periodic=False, core_ns=core_ns)
