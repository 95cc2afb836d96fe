"""The plant's side of the ROS contract, without a node.

What it publishes at each step and how it takes a command, shared by the plant node (DDS
engine) and the in-process engine.

:class:`PlantIO` wraps :class:`stewart_sim.plant.core.PlantCore`. Each method returns the
messages to publish as ``(topic, CDR bytes)`` pairs, in publication order, so the DDS node
publishes exactly what the in-process engine writes into its bag:

* every step: ``/legs/state``; every ``clock_every`` steps (default every step): ``/clock``;
* every ``monitor_every`` steps: ``/joint_states`` and ``/platform/true_motion``;
* every ``marker_every`` steps: ``/plant/markers``;
* with a tracker (:mod:`stewart_sim.plant.tracker`), every ``tracker.every`` steps:
  ``/tracker/pose``;
* ``/plant/status`` at the status period of simulated time and on events (a rejected command,
  entering or leaving an end stop, the drive's soft limits acting, the end of the run) — in
  lockstep a function of the simulation only; realtime adds its wall-clock rate and jitter.

Lockstep (:meth:`on_lockstep_command`): the command for step ``k`` (``ActuatorCurrents.step ==
k``) is validated and integrated over ``[t_k, t_k + dt]``; an invalid one is rejected (logged
and reported once per episode, counted) and never integrated. A repeat of an applied command is
ignored; a *different* command for a step already applied, or one for a step the plant has not
reached, comes from another commander (a second controller, another run on the ROS domain):
it is never integrated and :attr:`conflict` says what was seen (the node stops the run). After
a reset, commands still in flight for the old steps are ignored, not rejected. When
``end_step`` is reached the plant is FINISHED: it publishes its last status and takes no
further command.

Realtime (:meth:`realtime_step`): the node calls it on its wall-clock schedule with the latest
fresh valid command, or None for the safe action; the status mode is ``waiting`` until the
first command is applied.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, List, Optional, Sequence, Tuple

import numpy as np
from visualization_msgs.msg import Marker

from stewart_interfaces.msg import PlantStatus
from stewart_ros import wire
from stewart_ros.topics import (TOPIC_CLOCK, TOPIC_JOINT_STATES, TOPIC_LEG_STATE,
                                TOPIC_MARKERS, TOPIC_PLANT_STATUS, TOPIC_TRACKER_POSE,
                                TOPIC_TRUE_MOTION)
from stewart_sim.plant.core import PlantCore

if TYPE_CHECKING:
    from stewart_sim.plant.tracker import PoseTracker

__all__ = ['PlantIO', 'PlantIOConfig', 'Outputs', 'MODE_NAMES', 'REJECTION_QUIET_S',
           'APPLIED_KEPT']

Outputs = List[Tuple[str, bytes]]
Log = Callable[[str, str], None]       # (level 'info' | 'warn' | 'error', text)

#: Applied commands kept (by step) to tell a repeat from a second commander's command.
APPLIED_KEPT = 64
#: A leg this close to its soft limit (or beyond it) is held there, not braked: the drive holds
#: it at the limit to a few micrometres.
_AT_SOFT_LIMIT_M = 1.0e-4
#: Display markers: the identity orientation (x, y, z, w), no points for a single shape, and
#: the thickness of the base and platform discs [m].
_UPRIGHT = (0.0, 0.0, 0.0, 1.0)
_NO_POINTS = np.empty((0, 3))
_NO_POINTS.flags.writeable = False
_DISC_THICKNESS_M = 0.02
#: A rejection episode of a publisher ends when it sends a valid command, or after this long
#: (simulated time) without a rejected command from it: it stopped.
REJECTION_QUIET_S = 1.0
MODE_NAMES = {PlantStatus.MODE_RUNNING: 'running', PlantStatus.MODE_WAITING: 'waiting',
              PlantStatus.MODE_SAFE_STATE: 'safe_state', PlantStatus.MODE_END_STOP: 'end_stop',
              PlantStatus.MODE_FINISHED: 'finished'}


@dataclass(frozen=True)
class PlantIOConfig:
    """Output rates and the end of a run, in steps of the plant.

    Attributes
    ----------
    timing_mode : str
        ``lockstep`` or ``realtime`` (reported in the status).
    monitor_every, marker_every, status_every : int
        Publish the monitoring topics, the markers, the periodic status every this many
        steps (>= 1).
    clock_every : int
        Publish ``/clock`` on the steps ``k % clock_every == 0`` (>= 1; 1 = every step, what a
        demand producer answering each tick needs; a look-ahead producer needs only a tick
        every ``lookahead + 1`` steps, and each tick it does not need is a wake-up of its
        process on the loop's cores).
    end_step : int
        Lockstep: the run ends once this step's outputs are published; 0 = no end.
    """

    timing_mode: str
    monitor_every: int
    marker_every: int
    status_every: int
    end_step: int = 0
    clock_every: int = 1


class PlantIO:
    """Messages of the plant at each step (see the module docstring)."""

    def __init__(self, core: PlantCore, config: PlantIOConfig, log: Log,
                 tracker: Optional['PoseTracker'] = None) -> None:
        self.core = core
        #: The simulated pose tracker (None: no /tracker/pose).
        self.tracker = tracker
        self.config = config
        self._log = log
        self._dt_ns = int(round(core.dt_s * 1e9))
        self._z0 = core.platform.neutral_height_m
        self._base_marker: Optional[wire.MarkerShape] = None     # built by marker_shapes
        self._platform_size_m = (0.0, 0.0, 0.0)
        #: z_p0 [m] the true motion's absolute height is taken from.
        self.neutral_height_m = self._z0
        self.mode = PlantStatus.MODE_WAITING
        self.rejected = 0
        #: What showed another commander (empty while none): two different commands for one
        #: step, or a command for a step the plant has not reached.
        self.conflict = ''
        self._applied: dict[int, bytes] = {}     # recent applied commands by step (lockstep)
        self._after_reset = True                 # until the first applied command
        self._last_realtime_step = -1
        self._soft_reported = ''                 # '', 'braking' or 'stroke' (this episode)
        self._soft_quiet = 0
        self.watchdog_trips = 0
        self.message = ''
        self._episodes: set[str] = set()
        #: Open rejection episodes: (kind, source) -> the step of their last rejection.
        self._rejections: dict[tuple[str, int | None], int] = {}
        self._quiet_steps = max(1, int(round(REJECTION_QUIET_S / core.dt_s)))
        self._on_stop = False
        self.new_rejection = False
        #: Topics not to build (the in-process engine skips what its bag does not record;
        #: nothing else depends on them).
        self.skip: frozenset[str] = frozenset()

    # -- state ------------------------------------------------------------------------------
    @property
    def step_index(self) -> int:
        """Index of the current step (its outputs are the latest published)."""
        return self.core.step_index

    @property
    def stamp_ns(self) -> int:
        """Simulated time of the current step (ns): ``step * dt`` exactly."""
        return self.core.step_index * self._dt_ns

    @property
    def finished(self) -> bool:
        """Lockstep: the end step is reached; no more steps."""
        return self.mode == PlantStatus.MODE_FINISHED

    @property
    def plain_running(self) -> bool:
        """Running, off the end stops, no soft-limit report open.

        A step without plant events unless its own outputs carry one (the in-process engine's
        block path steps only these).
        """
        return (self.mode == PlantStatus.MODE_RUNNING and not self._on_stop
                and not self._soft_reported and not self.conflict)

    @property
    def hop_ready(self) -> bool:
        """Lockstep, and a valid command for this step would only be applied and stepped.

        When this holds, :meth:`on_lockstep_command` of a valid command for the current step
        changes nothing of the adapter but its recent commands and ``new_rejection`` (no
        episode to end, no rejection episode to close, not after a reset, running off the
        end stops and soft limits) and steps the core without drawing sensor noise: what the
        plant node's compiled hop (:mod:`stewart_sim.plant.hop`) does, followed by
        :meth:`after_hops`.
        """
        noise = self.core.sensor
        return (self.config.timing_mode == 'lockstep' and self.plain_running
                and not self._episodes and not self._rejections and not self._after_reset
                and not (noise.length_noise_m or noise.velocity_noise_m_s
                         or noise.force_noise_n))

    def next_output_step(self, k: int) -> int:
        """Return the first step after ``k`` whose outputs are more than its LegState.

        A periodic output is due there (``/clock``, the monitoring topics, markers, a tracker
        sample, the lockstep status); events come on top. The node's compiled hops end a run
        at that step (:mod:`stewart_sim.plant.hop_loop`), and :meth:`outputs` builds the rest.
        """
        cfg, skip = self.config, self.skip
        periods = [cfg.clock_every]
        if not {TOPIC_JOINT_STATES, TOPIC_TRUE_MOTION} <= skip:
            periods.append(cfg.monitor_every)
        if TOPIC_MARKERS not in skip:
            periods.append(cfg.marker_every)
        if self.tracker is not None and TOPIC_TRACKER_POSE not in skip:
            periods.append(self.tracker.every)
        if cfg.timing_mode == 'lockstep' and TOPIC_PLANT_STATUS not in skip:
            periods.append(cfg.status_every)
        return min((k // every + 1) * every for every in periods)

    # -- events -----------------------------------------------------------------------------
    def event(self, key: str, text: str, level: str = 'warn') -> bool:
        """Log an event once per episode and remember it for the status; True if new."""
        self.message = text
        if key in self._episodes:
            return False
        self._episodes.add(key)
        self._log(level, text)
        return True

    def end_episodes(self, rejections: bool = True) -> None:
        """Mark normal operation resumed: the next event of any kind is logged again.

        ``rejections=False`` keeps the rejection episodes: those end per publisher
        (:meth:`_accepted`), not because another publisher's command was good.
        """
        self._episodes.clear()
        if rejections:
            self._rejections.clear()

    def _accepted(self, source: int | None) -> None:
        """End the rejection episodes of ``source`` (it sent a valid command) and quiet ones.

        An unknown publisher (``source`` None) ends no episode by a valid command: it may be
        another publisher's. Its episodes end when quiet.
        """
        if not self._rejections:
            return
        k = self.core.step_index
        for episode, last in list(self._rejections.items()):
            if (source is not None and episode[1] == source) or k - last >= self._quiet_steps:
                del self._rejections[episode]

    def reset(self, pose: np.ndarray) -> None:
        """Reset the core to rest at ``pose`` (raises like :meth:`PlantCore.reset`); waiting.

        Commands in flight for the steps before the reset are then ignored, not rejected.
        """
        self.core.reset(pose)
        self.mode = PlantStatus.MODE_WAITING
        self.message = 'reset'
        self._applied.clear()
        self._after_reset = True
        self._on_stop = False
        self._soft_reported, self._soft_quiet = '', 0
        self.end_episodes()

    # -- outputs ----------------------------------------------------------------------------
    def status(self, rate_hz: float = 0.0, jitter_p99_s: float = 0.0) -> bytes:
        """``/plant/status`` now (rates are wall-clock facts: 0 unless the caller measured)."""
        return self.status_of(self.core.step_index,
                              (self.core.outputs.end_stop_force_n != 0.0).tolist(), rate_hz,
                              jitter_p99_s)

    def status_of(self, step: int, on_end_stop: list[bool], rate_hz: float = 0.0,
                  jitter_p99_s: float = 0.0) -> bytes:
        """``/plant/status`` of ``step`` with the adapter's mode, counters and message.

        :meth:`status` at the current step; the in-process engine's block path calls it for
        the periodic statuses of the plain steps it stepped compiled (nothing else of the
        status changes on such a step).
        """
        return wire.encode_plant_status(
            step * self._dt_ns, self.mode, MODE_NAMES[self.mode], self.config.timing_mode,
            step, step * self.core.dt_s, float(rate_hz), float(jitter_p99_s), self.rejected,
            self.watchdog_trips, on_end_stop, self.message)

    def outputs(self, status: bool = False) -> Outputs:
        """Return the messages of the current step; ``status`` forces a status message."""
        k = self.core.step_index
        stamp = self.stamp_ns
        m = self.core.measurement
        # LegState first: the controller waits for it (the critical path of lockstep).
        msgs: Outputs = [
            (TOPIC_LEG_STATE, wire.encode_leg_state(stamp, m.length_m, m.velocity_m_s,
                                                    m.force_n))]
        cfg = self.config
        if k % cfg.clock_every == 0:
            msgs.append((TOPIC_CLOCK, wire.encode_clock(stamp)))
        skip = self.skip
        if k % cfg.monitor_every == 0:
            if TOPIC_JOINT_STATES not in skip:
                msgs.append((TOPIC_JOINT_STATES, wire.encode_joint_state(
                    stamp, m.length_m, m.velocity_m_s, m.force_n)))
            if TOPIC_TRUE_MOTION not in skip:
                out = self.core.outputs
                msgs.append((TOPIC_TRUE_MOTION, wire.encode_motion(stamp, out.pose, out.twist,
                                                                   out.accel, self._z0)))
        if k % cfg.marker_every == 0 and TOPIC_MARKERS not in skip:
            msgs.append((TOPIC_MARKERS, wire.encode_marker_array(stamp, self.marker_shapes())))
        tracker = self.tracker
        if tracker is not None and k % tracker.every == 0 and TOPIC_TRACKER_POSE not in skip:
            msgs.append((TOPIC_TRACKER_POSE, tracker.message(stamp, self.core.outputs.pose)))
        status = self._events(k) or status
        if (status or (cfg.timing_mode == 'lockstep' and k % cfg.status_every == 0)) \
                and TOPIC_PLANT_STATUS not in skip:
            msgs.append((TOPIC_PLANT_STATUS, self.status()))
        return msgs

    def _events(self, k: int) -> bool:
        """Note soft-limit, end-stop and end-of-run events of step ``k``; True: a status is due."""
        cfg = self.config
        due = False
        soft = self.core.soft_limited
        if soft is not None:
            self._soft_quiet = 0
            due = self._soft_event(soft)
        elif self._soft_reported:
            # Released only after a quiet status period: a leg held at its soft limit
            # alternates between limited and not from step to step.
            self._soft_quiet += 1
            if self._soft_quiet >= cfg.status_every:
                self._soft_reported = ''
                self.message = 'drive soft limits released'
                due = True
        on_stop = bool(self.core.outputs.end_stop_force_n.any())     # any leg's force != 0
        if on_stop != self._on_stop:
            self._on_stop = on_stop
            due = True
            if self.mode in (PlantStatus.MODE_RUNNING, PlantStatus.MODE_END_STOP):
                self.mode = PlantStatus.MODE_END_STOP if on_stop else PlantStatus.MODE_RUNNING
            self.message = ('a leg reached a stroke end stop' if on_stop
                            else 'all legs within their strokes again')
        if cfg.end_step and k >= cfg.end_step and not self.finished:
            self.mode = PlantStatus.MODE_FINISHED
            self.message = f'run finished at step {k} (t = {self.core.time_s:.6f} s)'
            self._log('info', self.message)
            due = True
        return due

    def _soft_event(self, soft: np.ndarray) -> bool:
        """Say (once per episode and kind) that the drive brakes, or holds at a soft limit.

        ``braking``: the braking envelope acts (a leg approaches a stroke end faster than the
        drive can stop it; stroke is left). ``stroke``: a leg is within the soft-limit margin
        of its stroke end (to :data:`_AT_SOFT_LIMIT_M`). Returns True when a status is due.
        """
        lengths = self.core.outputs.lengths_m
        platform, margin_m = self.core.platform, self.core.safety.soft_limits.margin_m
        left_m = np.minimum(lengths - platform.min_length_m, platform.max_length_m - lengths)
        legs = np.flatnonzero(soft)
        at_limit = bool(np.any(left_m[legs] <= margin_m + _AT_SOFT_LIMIT_M))
        kind = 'stroke' if at_limit else 'braking'
        if self._soft_reported in (kind, 'stroke'):      # 'stroke' follows 'braking', not back
            return False
        self._soft_reported = kind
        names = [int(i) + 1 for i in legs]
        if at_limit:
            self.message = (f'drive soft stroke limit acting on leg(s) {names}: held within '
                            f'{margin_m * 1e3:g} mm of the stroke end, whatever the command')
        else:
            self.message = (f'drive braking leg(s) {names} '
                            f'({float(left_m[legs].min()) * 1e3:.1f} mm of stroke left): the '
                            'command would reach a stroke end faster than the drive can stop')
        self._log('warn', self.message)
        return True

    def marker_shapes(self) -> list[wire.MarkerShape]:
        """Return base, platform, legs and joints for RViz/Foxglove at the current state."""
        base, top = self.core.leg_endpoints()
        pose = self.core.outputs.pose
        if self._base_marker is None:                 # what does not move, once
            base_d = 2.0 * float(np.max(np.linalg.norm(base[:, :2], axis=1)))
            top_d = 2.0 * self.core.platform.params.geometry.top_radius_m
            self._base_marker = wire.MarkerShape(
                'base', 0, Marker.CYLINDER, (0.0, 0.0, -0.01), _UPRIGHT,
                (base_d, base_d, _DISC_THICKNESS_M), (0.5, 0.5, 0.5, 1.0), _NO_POINTS)
            self._platform_size_m = (top_d, top_d, _DISC_THICKNESS_M)
        ends = np.empty((12, 3))                      # base_1, top_1, base_2, top_2, ...
        ends[0::2], ends[1::2] = base, top
        return [
            self._base_marker,
            wire.MarkerShape('platform', 1, Marker.CYLINDER,
                             (float(pose[0]), float(pose[1]), float(pose[2]) + self._z0),
                             wire.quaternion_xyzw(float(pose[3]), float(pose[4]),
                                                  float(pose[5])),
                             self._platform_size_m, (0.2, 0.4, 0.9, 1.0), _NO_POINTS),
            wire.MarkerShape('legs', 2, Marker.LINE_LIST, (0.0, 0.0, 0.0), _UPRIGHT,
                             (0.03, 0.0, 0.0), (0.9, 0.5, 0.1, 1.0), ends),
            wire.MarkerShape('joints', 3, Marker.SPHERE_LIST, (0.0, 0.0, 0.0), _UPRIGHT,
                             (0.05, 0.05, 0.05), (0.1, 0.1, 0.1, 1.0), ends),
        ]

    # -- commands ---------------------------------------------------------------------------
    def decode_command(self, data: bytes, source: int | None = None) -> wire.Currents | None:
        """Decode and validate a command from publisher ``source`` (None: unknown).

        On failure report it (once per episode) and return None. The step number is not
        checked here.
        """
        try:
            cmd = wire.decode_currents(data)
        except wire.WireError as err:
            self._reject('malformed', f'rejected a malformed ActuatorCurrents message: {err}',
                         source)
            return None
        reason = self.core.check_command(cmd.total_a)
        if reason is not None:
            self._reject('invalid', f'rejected the command for step {cmd.step}: {reason}',
                         source)
            return None
        return cmd

    def _reject(self, key: str, text: str, source: int | None = None) -> None:
        """Count a rejected command; log it and flag a status only at an episode's start.

        An episode is one publisher's (``source``, None = unknown): it ends with that known
        publisher's next valid command, or once no rejected command came from it for
        :data:`REJECTION_QUIET_S`; another publisher's valid commands never end it. (The DDS
        node cannot tell publishers apart: rclpy 7.1.6's MessageInfo has no publisher GID and
        its EventsExecutor passes no MessageInfo at all; its episodes end when quiet.)
        """
        self.rejected += 1
        self.message = text
        k = self.core.step_index
        episode = (key, source)
        last = self._rejections.get(episode)
        self.new_rejection = last is None or k - last >= self._quiet_steps
        self._rejections[episode] = k
        if self.new_rejection:
            self._log('error', text)

    def rejection_status(self) -> Outputs:
        """Return the status that reports a rejection, when it started a new episode."""
        return [(TOPIC_PLANT_STATUS, self.status())] if self.new_rejection else []

    def step(self, currents_a: np.ndarray) -> Outputs:
        """Integrate one step with ``currents_a`` (validated) and return the new outputs."""
        self.core.step(currents_a)
        status = False
        if self.mode == PlantStatus.MODE_WAITING:
            self.mode = PlantStatus.MODE_RUNNING
            self.message = 'first command applied: running'
            status = True
        return self.outputs(status=status)

    def realtime_step(self, currents_a: np.ndarray | None) -> Outputs:
        """Realtime: one step with the latest fresh valid command, or (None) the safe action.

        The safe action is always applicable (limited and slew-limited by the core); the mode
        stays ``waiting`` until a command is applied, whatever the plant steps before it.
        """
        if currents_a is None:
            self.core.step_safe()
            return self.outputs()
        return self.step(currents_a)

    def _conflict(self, text: str) -> Outputs:
        """Report another commander: logged and published once (the first one seen)."""
        if self.conflict:
            return []
        self.conflict = text
        self.message = text
        self._log('error', text)
        return [(TOPIC_PLANT_STATUS, self.status())]

    def on_realtime_command(self, data: bytes, source: int | None = None
                            ) -> Tuple[wire.Currents | None, Outputs]:
        """Realtime: decode and validate a command; ``(command or None, status to publish)``.

        ``source``: the publisher, when known (None: unknown; :meth:`_reject`). Two
        different commands with the same step number among the recent ones show a second
        commander (:attr:`conflict`); the node then keeps the drive in its safe action.
        """
        self.new_rejection = False
        cmd = self.decode_command(data, source)
        if cmd is None:
            return None, self.rejection_status()
        self._accepted(source)
        if cmd.step + APPLIED_KEPT < self._last_realtime_step:
            self._applied.clear()          # the steps started again: a restarted controller
        self._last_realtime_step = cmd.step
        before = self._applied.get(cmd.step)
        raw = bytes(data)
        if before is not None and before != raw:
            return None, self._conflict(
                f'two different commands for step {cmd.step}: another controller publishes '
                '/legs/currents (another run on this ROS_DOMAIN_ID?)')
        self._applied[cmd.step] = raw
        self._applied.pop(cmd.step - APPLIED_KEPT, None)
        return cmd, []

    def forget_commands(self) -> None:
        """Forget the recent commands (a controller restart starts its steps again)."""
        self._applied.clear()

    def after_block(self, steps: int, drive_out: np.ndarray, time_s: float) -> None:
        """Leave plant and adapter as ``steps`` applied lockstep commands would.

        For the in-process engine's block path, which stepped the core's drive compiled
        (:meth:`PlantCore.after_compiled_steps` brings the core up to date) while the plant was
        running, off its end stops and soft limits, with valid commands for its own steps. The
        recent commands kept to tell another commander's are not kept (in one process there
        is none).
        """
        self.core.after_compiled_steps(steps, drive_out, time_s)
        if steps and self._episodes:
            self.end_episodes()
        self._after_reset = self._after_reset and not steps

    def after_hops(self, steps: int, drive_out: np.ndarray, time_s: float,
                   commands: Sequence[bytes]) -> None:
        """Leave plant and adapter as ``steps`` applied lockstep commands would.

        For the plant node's compiled hop (:mod:`stewart_sim.plant.hop`), which stepped the
        core's drive ``steps`` times with valid commands for its own steps while
        :attr:`hop_ready` held, from an unknown publisher (``source`` None).
        ``drive_out``: the drive step's array of the last of them; ``time_s`` [s]: the model's
        time after it; ``commands``: the applied commands' bytes in step order, ending with
        the last step's, at least the last ``min(steps, APPLIED_KEPT)`` (the older ones are
        not kept). The step's outputs are then :meth:`outputs` (their events are noted
        there, as after :meth:`step`).
        """
        kept = min(steps, APPLIED_KEPT)
        if len(commands) < kept:
            raise ValueError(f'after_hops: {len(commands)} commands for {steps} steps; the '
                             f'last {kept} are kept')
        if steps <= 0:
            return
        k0 = self.core.step_index
        self.core.after_compiled_steps(steps, drive_out, time_s)
        self.new_rejection = False
        if self._episodes:
            self.end_episodes(rejections=False)
        last = k0 + steps - 1        # _accepted(None) at each step: quiet episodes end
        for episode, at in list(self._rejections.items()):
            if last - at >= self._quiet_steps:
                del self._rejections[episode]
        self._after_reset = False
        applied, first_kept = self._applied, k0 + steps - kept
        recent = list(commands[len(commands) - kept:])
        for k in range(k0, k0 + steps):
            # As each command's applied[k] = data, then the pop of the one APPLIED_KEPT
            # older: a command older than the kept ones would be popped within these steps.
            if k >= first_kept:
                applied[k] = bytes(recent[k - first_kept])
            applied.pop(k - APPLIED_KEPT, None)

    def on_lockstep_command(self, data: bytes, source: int | None = None
                            ) -> Tuple[bool, Outputs]:
        """Apply the command of the current step (``source``: as :meth:`on_realtime_command`).

        Returns
        -------
        applied, outputs
            ``(True, the next step's outputs)``; or ``(False, [])`` for a command not applied
            (another step, or after the end), with the status that reports a rejection when
            the command was invalid.
        """
        if self.finished:
            self.event('finished', 'command after the end of the run ignored', 'info')
            return False, []
        self.new_rejection = False
        k = self.core.step_index
        try:
            cmd = wire.decode_currents(data)
        except wire.WireError as err:
            self._reject('malformed', f'rejected a malformed ActuatorCurrents message: {err}',
                         source)
            return False, self.rejection_status()
        step = cmd.step
        if step != k and self._after_reset:
            # In flight before the reset (or before this plant started): neither applied nor
            # an error.
            self.event('stale', f'ignored a command for step {step} sent before the reset '
                       f'(the plant is at step {k})', 'info')
            return False, []
        if step < k:
            before = self._applied.get(step)
            if before is not None and before != bytes(data):
                return False, self._conflict(
                    f'two different commands for step {step}: another controller publishes '
                    '/legs/currents (another run on this ROS_DOMAIN_ID?)')
            self.event(f'old{step}', f'ignored a repeated command for step {step} '
                       f'(the plant is at step {k})', 'info')
            return False, []
        if step > k:
            return False, self._conflict(
                f'a command for step {step} while the plant is at step {k}: a foreign step '
                'sequence (another plant or run on this ROS_DOMAIN_ID?)')
        reason = self.core.check_command(cmd.total_a)
        if reason is not None:
            self._reject('invalid', f'rejected the command for step {step}: {reason}', source)
            return False, self.rejection_status()
        if self._episodes:
            self.end_episodes(rejections=False)
        self._accepted(source)
        self._after_reset = False
        applied = self._applied
        applied[k] = bytes(data)
        applied.pop(k - APPLIED_KEPT, None)
        return True, self.step(cmd.total_a)
