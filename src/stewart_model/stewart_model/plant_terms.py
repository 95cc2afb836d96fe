"""The plant's settings and per-leg laws, below both its numpy path and the compiled kernels.

:mod:`.plant_dynamics` (the numpy path, :class:`PlantModel`) and :mod:`.kernels` (the
compiled step) both read these: the settings (:class:`PlantConfig`), the rows of the output
array, the actuator constants of a platform and the per-leg laws written once for floats and
arrays (end stops, soft stroke limits, Euler rates). Here so that neither imports the other's
module for them (no import cycle); :mod:`.plant_dynamics` re-exports every name.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any, Tuple

from .actuator import friction_angle_rad, lead_angle_rad, total_inertia_kg_m2
from .errors import ParameterError
from .geometry import Platform
from .rotations import euler_rates_kernel as _euler_rates

__all__ = ['BACKENDS', 'OUTPUT_ROWS', 'PlantConfig', 'ActuatorConstants', 'actuator_constants',
           'end_stop_leg', 'soft_limit_leg', 'euler_rates_kernel']


#: Ways :class:`PlantModel` can evaluate a step (:attr:`PlantConfig.backend`).
BACKENDS = ('compiled', 'python')


#: Rows of :meth:`PlantModel.output_array` (the :class:`PlantOutputs` fields; the last row
#: is zeros, unused).
OUTPUT_ROWS = ('accel', 'lengths_m', 'length_rates_m_s', 'screw_force_n', 'end_stop_force_n',
               'currents_a', 'current_saturated', 'pose', 'twist', 'spare')


@dataclass(frozen=True)
class PlantConfig:
    """Numerical settings of the plant.

    Attributes
    ----------
    dt_s : float
        Default step [s] (1 ms).
    substeps : int
        RK4 substeps per step (>= 1).
    end_stop_stiffness_n_per_m : float
        Spring rate of each end stop [N/m]. 2e7 N/m: 1 mm penetration at 20 kN
        (above the 30 A force); with ~525 kg per leg the contact mode is ~31 Hz,
        ``omega dt = 0.2`` at 1 ms, well inside RK4's stability region.
    end_stop_damping_n_s_per_m : float
        Damping of each end stop [N s/m]; 1.4e5 is about 0.7 of critical for 525 kg.
    friction_passes : int
        Fixed-point passes that make joint-friction magnitudes and the screw's
        power-flow sign consistent with the accelerations (>= 1). Friction is
        ~c/l ~ 0.3 % of the load, so each pass gains ~3 decades; 3 is ample.
    limit_current : bool
        Clip the input to ``+-actuator.current_limit_a`` as the drive would.
    backend : {'compiled', 'python'}
        How :class:`PlantModel` runs a step: ``compiled`` with numba
        (:mod:`.kernels`), ``python`` the same functions run by CPython (the
        reference, ~400x slower). Results are bit-identical (a test).
    """

    dt_s: float = 1e-3
    substeps: int = 1
    end_stop_stiffness_n_per_m: float = 2.0e7
    end_stop_damping_n_s_per_m: float = 1.4e5
    friction_passes: int = 3
    limit_current: bool = True
    backend: str = 'compiled'

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt_s) and self.dt_s > 0.0):
            raise ParameterError(f'PlantConfig.dt_s: must be > 0, got {self.dt_s!r}.')
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ParameterError(f'PlantConfig.substeps: must be an integer >= 1, '
                                 f'got {self.substeps!r}.')
        if int(self.friction_passes) != self.friction_passes or self.friction_passes < 1:
            raise ParameterError(f'PlantConfig.friction_passes: must be an integer >= 1, '
                                 f'got {self.friction_passes!r}.')
        if self.backend not in BACKENDS:
            raise ParameterError(f'PlantConfig.backend: must be one of {BACKENDS}, '
                                 f'got {self.backend!r}.')
        for name in ('end_stop_stiffness_n_per_m', 'end_stop_damping_n_s_per_m'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f'PlantConfig.{name}: must be >= 0, got {v!r}.')


def end_stop_leg(length: Any, v: Any, l_min: float, l_max: float, k: float, c: float,
                 select: Any, minimum: Any, maximum: Any) -> Any:
    """Evaluate the end-stop law of :func:`end_stop_force_n`, one leg (floats) or arrays.

    ``select(cond, a, b)``, ``minimum``, ``maximum``: ``np.where``, ``np.minimum``,
    ``np.maximum`` on arrays; compiled code passes the scalar equivalents.
    """
    over = length - l_max
    under = l_min - length
    f_hi = select(over > 0.0, minimum(0.0, -k * over - c * v), 0.0)
    f_lo = select(under > 0.0, maximum(0.0, k * under - c * v), 0.0)
    return f_hi + f_lo


def soft_limit_leg(current: Any, length: Any, rate: Any, s_min: float, s_max: float,
                   a2: float, kv: float, kp: float, sqrt: Any, minimum: Any, maximum: Any) -> Any:
    r"""Return the current a drive with soft stroke limits lets through, one leg or arrays.

    With the soft limits ``s_min``, ``s_max`` [m], distances ``d_up = s_max - l`` and
    ``d_lo = l - s_min`` and the braking envelope ``v_env(d) = sqrt(a2 max(d, 0))`` (``a2`` =
    twice the planned deceleration [m/s^2]), the current [A] is bounded to

    .. math::

        -\bigl(k_v (v_{env}(d_{lo}) + \dot l) + k_p \min(d_{lo}, 0)\bigr) \le i \le
        k_v (v_{env}(d_{up}) - \dot l) + k_p \min(d_{up}, 0)

    (``kv`` [A s/m], ``kp`` [A/m]). ``sqrt``, ``minimum``, ``maximum``: ``np.sqrt``,
    ``np.minimum``, ``np.maximum`` on arrays (``stewart_sim.plant.core.drive_soft_limit``);
    compiled code passes the scalar equivalents (the plant's drive step), the same IEEE
    operations in the same order.
    """
    d_up = s_max - length
    d_lo = length - s_min
    high = kv * (sqrt(a2 * maximum(d_up, 0.0)) - rate) + kp * minimum(d_up, 0.0)
    low = -(kv * (sqrt(a2 * maximum(d_lo, 0.0)) + rate) + kp * minimum(d_lo, 0.0))
    return minimum(maximum(current, low), high)


class ActuatorConstants:
    """Screw/motor constants of the plant's actuator law (once per platform).

    ``phi`` (friction angle ``atan mu^b``) is per leg, (6,); the rest is common.
    """

    __slots__ = ('k_t', 'm_r', 'v_reg', 'lam', 'phi', 'r_b', 'limit', 'screw_friction')

    def __init__(self, platform: Platform) -> None:
        act = platform.actuator
        self.k_t = float(act.torque_constant_nm_per_a)
        self.m_r = total_inertia_kg_m2(act) * 2.0 * math.pi / act.screw_lead_m  # torque per l''
        self.v_reg = float(act.regularisation_velocity_m_s)
        self.lam = lead_angle_rad(act)
        self.phi = friction_angle_rad(platform)         # float, or (6,) per leg
        self.r_b = float(act.screw_radius_m)
        self.limit = float(act.current_limit_a)
        self.screw_friction = bool((platform.per_leg.screw_friction_coefficient > 0.0).any())


_ACT_CONSTANTS: 'weakref.WeakKeyDictionary[Platform, ActuatorConstants]' = (
    weakref.WeakKeyDictionary())


def actuator_constants(platform: Platform) -> ActuatorConstants:
    ac = _ACT_CONSTANTS.get(platform)
    if ac is None:
        ac = _ACT_CONSTANTS[platform] = ActuatorConstants(platform)
    return ac


def euler_rates_kernel(pitch: float, yaw: float, w0: float, w1: float, w2: float
                       ) -> Tuple[float, float, float]:
    """Roll, pitch, yaw rates [rad/s] from the world angular velocity (floats).

    :func:`stewart_model.rotations.euler_rates_kernel` with ``math.cos``, ``math.sin``, as
    the compiled plant step evaluates it.
    """
    return _euler_rates(pitch, yaw, w0, w1, w2, math.cos, math.sin)

