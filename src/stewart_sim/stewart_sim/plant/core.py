"""The plant simulator without ROS: the exact model, its sensors, its safety logic.

:class:`PlantCore` wraps :class:`stewart_model.plant_dynamics.PlantModel` (the forward dynamics of
the exact multibody model) with what a real machine adds around its mechanics:

* sensors: motor encoders (leg length quantised to ``lead / counts``, velocity from the encoder
  difference over a step, as a drive computes it), axial load cells, optional Gaussian noise,
  all from one seeded generator so runs are reproducible. Each encoder reads the true actuated
  length plus the zero offset of the plant's parameters (``sensors.encoder_offset_m``,
  :attr:`stewart_model.geometry.Platform.encoder_offsets_m`), added before quantisation as an
  encoder zeroed at the wrong place would;
* command validation: wrong size, non-finite, or beyond ``max_command_current_a`` is rejected with
  a reason and never integrated;
* a safe action for the watchdog: ``hold`` (the drive holds the leg lengths it had at the trip with
  a gravity-compensating current plus a PD on length, limited to the current limit and
  slew-limited, so the plant can always apply it) or ``zero`` (the drive is disabled: zero
  current, the platform sinks and back-drives the screws onto the lower end stops);
* drive-side soft stroke limits (:func:`drive_soft_limit`): like a servo drive, the plant's drive
  brakes a leg that approaches a stroke end faster than it can stop and holds it at the soft
  limit (``SoftLimitConfig.margin_m`` inside the stroke), whatever the command; the mechanical end
  stop is the last line, not the first. Inside the braking envelope the command passes unchanged
  (bit for bit), so normal runs are not affected;
* a bumpless transfer: after the safe state the currents move from the safe action's to the
  commanded ones at no more than ``SafetyConfig.hold_slew_a_per_s``.

The node (:mod:`stewart_sim.plant.node`) only decides *when* to step and publishes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stewart_model.actuator import motor_current
from stewart_model.dynamics import inverse_dynamics
from stewart_model.geometry import Platform
from stewart_model.kinematics import require_in_workspace
from stewart_model.plant_dynamics import (OUTPUT_ROWS, PLANT_KERNEL_PARTS, PlantConfig, PlantModel,
                                          PlantOutputs, encoder_readings, soft_limit_leg)
from stewart_model.rotations import rotation_matrix

__all__ = ['SensorConfig', 'SafetyConfig', 'SoftLimitConfig', 'Measurement', 'PlantCore',
           'SAFE_ACTIONS', 'drive_soft_limit', 'load_compiled']

Array = NDArray[np.float64]
SAFE_ACTIONS = ('hold', 'zero')


@dataclass(frozen=True)
class SensorConfig:
    """Leg sensors.

    Attributes
    ----------
    encoder_counts_per_rev : int
        Motor encoder resolution (counts per screw revolution); 0 = ideal length sensor.
        Length resolution = screw lead / counts (17 bit and 10 mm lead: 76 nm).
    length_noise_m, velocity_noise_m_s, force_noise_n : float
        Standard deviation of additive Gaussian noise (m, m/s, N); 0 = none.
    seed : int
        Seed of the noise generator (same seed, same run).
    """

    encoder_counts_per_rev: int = 131072
    length_noise_m: float = 0.0
    velocity_noise_m_s: float = 0.0
    force_noise_n: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class SoftLimitConfig:
    """The drive's soft stroke limits (:func:`drive_soft_limit`).

    Attributes
    ----------
    enabled : bool
        Soft limits active (the drive is enabled; the ``zero`` safe action disables it).
    margin_m : float
        Soft limits this far inside each stroke end (m).
    braking_m_s2 : float
        Deceleration the drive plans with: a leg may approach its soft limit at no more than
        ``sqrt(2 * braking_m_s2 * distance)`` (m/s^2).
    velocity_gain_a_s_per_m : float
        Current per unit of speed above that envelope (A s/m).
    position_gain_a_per_m : float
        Current per unit of length beyond the soft limit (A/m).
    """

    enabled: bool = True
    margin_m: float = 0.003
    braking_m_s2: float = 1.0
    velocity_gain_a_s_per_m: float = 2000.0
    position_gain_a_per_m: float = 2.0e4


@dataclass(frozen=True)
class SafetyConfig:
    """Command validation, the watchdog's safe action and the drive's own limits.

    Attributes
    ----------
    max_command_current_a : float
        Commands beyond this magnitude (A) are rejected (out of range), not clipped.
    safe_action : str
        ``hold`` or ``zero`` (see module docstring).
    hold_kp_a_per_m, hold_kd_a_s_per_m : float
        PD gains of the ``hold`` action on leg length (A/m, A·s/m).
    current_limit_a : float
        The drive's current limit (A): the safe action never asks for more; 0 = the
        actuator's limit from the platform parameters.
    hold_slew_a_per_s : float
        Largest change of the safe action's current per second, and of the current while
        handing back from the safe action to fresh commands (A/s).
    soft_limits : SoftLimitConfig
        The drive's soft stroke limits.
    """

    max_command_current_a: float = 1000.0
    safe_action: str = 'hold'
    hold_kp_a_per_m: float = 870.0
    hold_kd_a_s_per_m: float = 44.0
    current_limit_a: float = 0.0
    hold_slew_a_per_s: float = 1000.0
    soft_limits: SoftLimitConfig = SoftLimitConfig()


def drive_soft_limit(currents_a: Array, lengths_m: Array, rates_m_s: Array, min_length_m: float,
                     max_length_m: float, config: SoftLimitConfig) -> tuple[Array, Array | None]:
    """Return the currents a servo drive with soft stroke limits lets through (numpy path).

    The law is :func:`stewart_model.plant_dynamics.soft_limit_leg` with the soft limits
    ``margin_m`` inside each stroke end: the drive brakes a leg that moves towards a soft
    limit faster than it could stop with deceleration ``braking_m_s2``, and pushes back in
    proportion to the length beyond it. A leg well inside its envelope gets exactly the
    commanded current. :class:`PlantCore` steps the same law compiled, inside its one call
    per step (``drive_kernel.plant_drive_step``; a test holds the two equal).

    Parameters
    ----------
    currents_a : ndarray (6,)
        Commanded currents (A).
    lengths_m, rates_m_s : ndarray (6,)
        Actuated lengths (m) and their rates (m/s) the drive measures.
    min_length_m, max_length_m : float
        Stroke ends (m).
    config : SoftLimitConfig

    Returns
    -------
    currents, engaged
        The currents let through (the input array itself when no leg is limited) and a (6,)
        bool mask of the legs the soft limits changed (None when none).
    """
    if not config.enabled:
        return currents_a, None
    out = soft_limit_leg(currents_a, lengths_m, rates_m_s, min_length_m + config.margin_m,
                         max_length_m - config.margin_m, 2.0 * config.braking_m_s2,
                         config.velocity_gain_a_s_per_m, config.position_gain_a_per_m,
                         np.sqrt, np.minimum, np.maximum)
    engaged = out != currents_a
    if not engaged.any():
        return currents_a, None
    return np.where(engaged, out, currents_a), engaged


@dataclass(frozen=True)
class Measurement:
    """What the sensors report at a step (all (6,))."""

    time_s: float
    length_m: Array
    velocity_m_s: Array
    force_n: Array


def load_compiled() -> None:
    """Load the compiled code a :class:`PlantCore` runs (numba's cache), once per process.

    A core loads it when it is built; a node calls this earlier, while DDS discovery connects
    it to its peers, so that its configure transition finds the code loaded (``run_node``'s
    ``preload``). The machine code is the same for every platform.
    """
    from stewart_model import kernels

    from . import drive_kernel

    kernels.ensure_loaded(parts=PLANT_KERNEL_PARTS)    # what the core's PlantModel loads
    drive_kernel.ensure_loaded()


class PlantCore:
    """Exact-model plant with sensors, command validation and a safe action.

    Parameters
    ----------
    platform : Platform
        Built from the platform parameter file.
    dt_s : float
        Step (s).
    substeps : int
        RK4 substeps per step.
    sensor, safety : SensorConfig, SafetyConfig
    initial_pose : array_like (6,)
        Start pose (x, y, heave, roll, pitch, yaw), at rest.
    """

    def __init__(self, platform: Platform, dt_s: float = 1e-3, substeps: int = 1,
                 sensor: SensorConfig | None = None, safety: SafetyConfig | None = None,
                 initial_pose: ArrayLike = (0.0,) * 6) -> None:
        self.platform = platform
        self.dt_s = float(dt_s)
        self.sensor = sensor or SensorConfig()
        self._safety = safety or SafetyConfig()
        if self._safety.safe_action not in SAFE_ACTIONS:
            raise ValueError(f"safe_action '{self.safety.safe_action}' is not one of "
                             f"{', '.join(SAFE_ACTIONS)}")
        self.model = PlantModel(platform, config=PlantConfig(dt_s=self.dt_s, substeps=substeps))
        a = platform.params.actuator
        self._length_quantum_m = (a.screw_lead_m / self.sensor.encoder_counts_per_rev
                                  if self.sensor.encoder_counts_per_rev > 0 else 0.0)
        self.step_index = 0
        #: Legs the drive's soft limits changed in the last step (None: none).
        self.soft_limited: Array | None = None
        # The drive's constants (from the safety configuration: see the ``safety`` setter)
        # and state for the compiled step (plant_drive_step): one call per step checks the
        # command, hands back, applies the soft limits, integrates and reads the sensors.
        # Each a named record and the float view the compiled step takes (the same memory).
        # Imported here, not with the module: the compiled layer imports numba, which a
        # process that only reads this module's configuration classes (the orchestrator
        # checking a run's parameters) does not need.
        from . import drive_kernel

        self._kernel = drive_kernel
        drive_kernel.ensure_loaded()
        self._drive_record, self._drive = drive_kernel.new_drive()
        self.safety = self._safety
        self._state_record, self._ds = drive_kernel.new_drive_state()
        st = self._state_record[0]
        # Encoder zero offsets of this (as-built) plant: measured = true + offset [m].
        st['encoder_offsets_m'] = platform.encoder_offsets_m
        self._encoder_offsets_m = st['encoder_offsets_m']
        self._last_counts = st['encoder_counts']   # the encoders' counts (in place)
        self._applied_a = st['applied_a']          # currents of the last step [A]
        self._soft_limited = st['soft_limited']    # legs the soft limits changed (0/1)
        self.reset(initial_pose)

    @property
    def safety(self) -> SafetyConfig:
        """Command validation, safe action and the drive's limits (may be replaced)."""
        return self._safety

    @safety.setter
    def safety(self, safety: SafetyConfig) -> None:
        # The compiled drive step reads these constants: packed again on every change.
        self._safety = safety
        self._current_limit_a = float(safety.current_limit_a
                                      or self.platform.params.actuator.current_limit_a)
        soft, d = safety.soft_limits, self._drive_record
        d['max_command_a'] = safety.max_command_current_a
        d['slew_step_a'] = safety.hold_slew_a_per_s * self.dt_s
        d['soft_min_m'] = self.platform.min_length_m + soft.margin_m
        d['soft_max_m'] = self.platform.max_length_m - soft.margin_m
        d['twice_braking_m_s2'] = 2.0 * soft.braking_m_s2
        d['velocity_gain_a_s_per_m'] = soft.velocity_gain_a_s_per_m
        d['position_gain_a_per_m'] = soft.position_gain_a_per_m
        d['length_quantum_m'] = self._length_quantum_m
        d['dt_s'] = self.dt_s

    # -- state -----------------------------------------------------------------------------
    def reset(self, pose: ArrayLike = (0.0,) * 6) -> None:
        """Put the platform at rest at ``pose``; raises StrokeLimitError outside the strokes."""
        p = np.asarray(pose, dtype=float).reshape(6)
        require_in_workspace(self.platform, p)
        self.model.reset(p, np.zeros(6), 0.0)
        self.step_index = 0
        self._rng = np.random.default_rng(self.sensor.seed)
        self._hold_lengths_m: Array | None = None
        self._hold_static_a = np.zeros(6)
        self._applied_a[:] = 0.0
        self._state_record['handing_back'] = 0.0     # not handing back from the safe action
        self._state_record['soft_limited_legs'] = 0.0
        self.soft_limited = None
        self._last_counts[:] = 0.0
        self._measurement = self._measure(first=True)

    @property
    def time_s(self) -> float:
        """Simulated time (s): step index × dt, so stamps never accumulate rounding."""
        return self.step_index * self.dt_s

    @property
    def outputs(self) -> PlantOutputs:
        """True outputs of the model at the current state."""
        return self.model.outputs()

    @property
    def measurement(self) -> Measurement:
        """Sensor readings at the current step."""
        return self._measurement

    # -- input -----------------------------------------------------------------------------
    def check_command(self, currents_a: ArrayLike) -> str | None:
        """Return why a current command is unacceptable, or None if it may be integrated."""
        values = np.asarray(currents_a, dtype=float)
        if values.shape != (6,):
            return f'expected 6 currents, got shape {values.shape}'
        # Every step: one conversion to floats and builtins on six of them (~1 us instead of
        # ~5 us of numpy reductions). A finite sum means finite values (NaN and inf
        # propagate); anything else takes the checks below, which say what is wrong.
        listed = values.tolist()
        if math.isfinite(sum(listed)) and \
                max(map(abs, listed)) <= self.safety.max_command_current_a:
            return None
        if not np.all(np.isfinite(values)):
            bad = [i + 1 for i in range(6) if not math.isfinite(values[i])]
            return f'non-finite current on leg(s) {bad}'
        limit = self.safety.max_command_current_a
        if np.any(np.abs(values) > limit):
            i = int(np.argmax(np.abs(values)))
            return f'current {values[i]:.3g} A on leg {i + 1} beyond the accepted +-{limit:g} A'
        return None

    @property
    def applied_currents_a(self) -> Array:
        """Currents the drive applied over the last step (A), after its own limits (a copy)."""
        return self._applied_a.copy()

    @property
    def safe_limit_a(self) -> float:
        """Largest current magnitude the safe action uses (A).

        The drive's limit, and never beyond what a command may ask (so the plant cannot reject
        its own safe action).
        """
        return min(self._current_limit_a, self.safety.max_command_current_a)

    def safe_currents(self) -> Array:
        """Currents of the safe action at the current state (A).

        ``hold``: gravity current at the trip pose plus a PD on the lengths held there, within
        :attr:`safe_limit_a` and changing by at most ``hold_slew_a_per_s`` per second from the
        currents of the last step. ``zero``: zeros.
        """
        if self.safety.safe_action == 'zero':
            return np.zeros(6)
        out = self.model.outputs()
        if self._hold_lengths_m is None:
            # Gravity compensation from the exact model at the pose of the trip, plus a PD on
            # the lengths held there: the drive's own position hold, not the controller's.
            # (Computed once: the PD keeps the pose at the trip pose.)
            self._hold_lengths_m = out.lengths_m.copy()
            static = inverse_dynamics(self.platform, out.pose, np.zeros(6), np.zeros(6),
                                      'exact')
            self._hold_static_a = motor_current(self.platform.params.actuator,
                                                static.axial_force_n, 0.0).current_a
        pd = (self.safety.hold_kp_a_per_m * (self._hold_lengths_m - out.lengths_m)
              - self.safety.hold_kd_a_s_per_m * out.length_rates_m_s)
        limit = self.safe_limit_a
        wanted = np.clip(self._hold_static_a + pd, -limit, limit)
        return self._slewed(wanted)

    def _slewed(self, wanted: Array) -> Array:
        """``wanted``, moved from the last applied currents by at most one step's slew."""
        du = self.safety.hold_slew_a_per_s * self.dt_s
        return np.asarray(np.clip(wanted, self._applied_a - du, self._applied_a + du),
                          dtype=float)

    def clear_hold(self) -> None:
        """Forget the held lengths and hand back to commands with a bounded current slew.

        This leaves the safe state.
        """
        self._hold_lengths_m = None
        self._state_record['handing_back'] = 1.0

    def step(self, currents_a: ArrayLike) -> Measurement:
        """Integrate one step with the (validated) currents held; return the new measurement.

        The drive's soft limits (:func:`drive_soft_limit`) and, after the safe state, the
        bounded hand-back slew apply on top of the command.

        Raises
        ------
        ValueError
            The command is not acceptable (:meth:`check_command` says why); nothing changes.
        """
        command = np.ascontiguousarray(currents_a, dtype=float)
        if command.shape != (6,):
            raise ValueError(self.check_command(command))
        return self._integrate(command, True, True, self.safety.soft_limits.enabled)

    def step_safe(self) -> Measurement:
        """Integrate one step with the safe action.

        Always applicable: within the drive's limit, slew-limited; ``zero`` disables the drive,
        soft limits included.
        """
        soft = self.safety.soft_limits.enabled and self.safety.safe_action != 'zero'
        return self._integrate(np.ascontiguousarray(self.safe_currents()), False, False, soft)

    def _integrate(self, currents: Array, check: bool, transfer: bool, soft: bool
                   ) -> Measurement:
        # One compiled call (plant_drive_step): the command check, the hand-back slew, the
        # soft limits at this state, the RK4 step, the outputs at the new state (the next
        # step's first RK4 stage reuses their state terms) and the encoders and load cells.
        model = self.model
        drive_kernel = self._kernel
        out = np.empty((drive_kernel.DRIVE_OUT_ROWS, 6))
        x, h, substeps, legs, constants, workspace = model.compiled_arrays()
        status = drive_kernel.plant_drive_step(x, currents, h, substeps, legs, constants,
                                               workspace, self._drive, self._ds, out, check,
                                               transfer, soft)
        if status == drive_kernel.DRIVE_REJECTED:
            raise ValueError(self.check_command(currents))
        if status != 0:
            model.raise_status(status, self._state_record[0]['work_a'])
        model.adopt_compiled_steps(model.current_time_s + self.dt_s, out, self._applied_a,
                                   copy=False)
        readings = out[len(OUTPUT_ROWS):]
        self._note_soft_limits()
        self.step_index += 1
        self._measurement = self._with_noise(readings)
        return self._measurement

    # -- compiled loops ---------------------------------------------------------------------
    def kernel_arrays(self) -> tuple:
        """Return the arguments of ``drive_kernel.plant_drive_step`` after the command.

        ``(state, h [s], substeps, leg table, constants, workspace, drive constants, drive
        state)``, for a compiled loop that steps the drive itself
        (``stewart_sim.engines.offline``); :meth:`after_compiled_steps` then brings the core up
        to date.
        """
        return (*self.model.compiled_arrays(), self._drive, self._ds)

    def after_compiled_steps(self, steps: int, drive_out: Array, time_s: float) -> None:
        """Leave the core as ``steps`` calls of :meth:`step` would have (after a compiled loop).

        ``drive_out`` is the drive step's array of the last of them, ``time_s`` [s] the
        model's time after it. No sensor noise (a compiled loop refuses it).
        """
        self.model.adopt_compiled_steps(time_s, drive_out, self._applied_a)
        self._note_soft_limits()
        self.step_index += steps
        self._measurement = self._with_noise(drive_out[len(OUTPUT_ROWS):].copy())

    def _note_soft_limits(self) -> None:
        # The legs the drive's soft limits changed in the last step, None if none.
        self.soft_limited = (self._soft_limited != 0.0
                             if self._state_record[0]['soft_limited_legs'] else None)

    # -- sensors ---------------------------------------------------------------------------
    def _measure(self, first: bool = False) -> Measurement:
        # Encoders and load cells (module docstring), compiled on the outputs' one array.
        # The encoder counts from its own (possibly wrong) zero: the offset is inside the
        # quantisation, and cancels in the count difference that gives the velocity.
        readings = np.empty((3, 6))
        encoder_readings(self.model.output_array(), self._encoder_offsets_m,
                         self._length_quantum_m, self.dt_s, self._last_counts, first, readings)
        return self._with_noise(readings)

    def _with_noise(self, readings: Array) -> Measurement:
        """Return the :class:`Measurement` of fresh ``readings`` (3, 6) with the sensors' noise."""
        length, velocity, force = readings[0], readings[1], readings[2]
        s = self.sensor
        if s.length_noise_m > 0:
            length = length + self._rng.normal(0.0, s.length_noise_m, 6)
        if s.velocity_noise_m_s > 0:
            velocity = velocity + self._rng.normal(0.0, s.velocity_noise_m_s, 6)
        if s.force_noise_n > 0:
            force = force + self._rng.normal(0.0, s.force_noise_n, 6)
        # As the frozen dataclass's __init__ would set the fields, without its per-field
        # object.__setattr__ (once per step).
        m = object.__new__(Measurement)
        m.__dict__.update(time_s=self.model.current_time_s, length_m=length,
                          velocity_m_s=velocity, force_n=force)
        return m

    def leg_endpoints(self) -> tuple[Array, Array]:
        """World positions of the base joints B_i and top joints T_i (6, 3) for display.

        ``T_i = x_p + R T_i^p`` (eq 20), as ``inverse_kinematics(...).top_joints_world`` gives
        it (``test/plant/test_plant_core.py`` holds them together); written out because the
        markers are built on the realtime stepping thread, where the batch machinery of
        ``inverse_kinematics`` cost 0.13 ms per call.
        """
        pose = self.model.state.pose
        position = np.array([pose[0], pose[1], pose[2] + self.platform.neutral_height_m])
        top = self.platform.top_joints_platform @ rotation_matrix(pose[3:]).T + position
        return self.platform.base_joints_world, top
