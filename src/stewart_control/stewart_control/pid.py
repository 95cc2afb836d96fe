r"""Per-leg PID on the actuated length (paper eq 33), with conditional-integration anti-windup.

Pure numpy, no ROS: the controller core (:mod:`stewart_control.controller`) owns one instance
for the six legs; :mod:`stewart_control.controller_node` binds its gains to ROS parameters.

Discrete law, for each leg at control step ``k`` with step ``dt_s``:

.. math::

    e_k = l^{a(d)}_k - l^a_k, \qquad \dot e_k = v^{(d)}_k - v_k,

    \Delta_k = k_i\, e_k\, dt_k, \qquad
    \tilde I_k = \operatorname{clip}(I_{k-1} + \Delta_k, \pm I_{max}),

    \tilde u_k = c^{(f)}_k + k_p e_k + \tilde I_k + k_D \dot e_k,

    I_k = \begin{cases} I_{k-1} & |\tilde u_k| > c_{max} \text{ and }
          \operatorname{sgn}\Delta_k = \operatorname{sgn}\tilde u_k \\
          \tilde I_k & \text{otherwise} \end{cases}

    c^{(b)}_k = k_p e_k + I_k + k_D \dot e_k .

The integral is accumulated as a current ``I`` [A] (the sum of ``k_i e dt``), so a change of
``k_i`` at run time does not make the output jump (bumpless, as ros-controls' ``Pid`` does).
It is the backward-Euler (implicit) rectangle rule: the error of step ``k`` enters the output
of step ``k``. The derivative term acts on the velocity error ``v^(d) - v`` as eq 33 writes it
(not on a differentiated length error), so it needs no filter.

Anti-windup is *conditional integration* (clamping): the integral is not updated in a step
where the total current including the feedforward ``c^(f)`` would be beyond the motor limit
``c_max`` and the update would push it further out. ``|I| <= I_max`` (``integral_limit_a``)
bounds it in addition, whatever the saturation state.

The law is written once, for one leg on floats (:func:`pid_leg`): :class:`PID` runs it per
channel in CPython, and the controller's compiled step (:mod:`stewart_control._compiled_step`)
compiles the same function with numba.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stewart_model.errors import InvalidInputError, ParameterError

__all__ = ['PIDGains', 'PIDOutput', 'PID', 'pid_leg']

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PIDGains:
    """Gains of the per-leg PID (paper eq 33; the paper prints ``k_p`` for its integral gain).

    Attributes
    ----------
    kp_a_per_m : float
        ``k_p``, proportional gain on the length error [A/m], >= 0.
    ki_a_per_m_s : float
        ``k_i``, integral gain [A/(m s)], >= 0.
    kd_a_s_per_m : float
        ``k_D``, gain on the velocity error [A s/m], >= 0.
    integral_limit_a : float
        Bound on the integral term ``|I|`` [A], > 0 (``inf`` for none).
    """

    kp_a_per_m: float
    ki_a_per_m_s: float
    kd_a_s_per_m: float
    integral_limit_a: float = math.inf

    def __post_init__(self) -> None:
        """Reject negative or non-finite gains, naming the field."""
        for name in ('kp_a_per_m', 'ki_a_per_m_s', 'kd_a_s_per_m'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0:
                raise ParameterError(f'{name}: must be a finite number >= 0, got {value!r}.')
        lim = self.integral_limit_a
        if isinstance(lim, bool) or not isinstance(lim, (int, float)) or math.isnan(lim) \
                or not lim > 0.0:
            raise ParameterError(f'integral_limit_a: must be > 0 (inf for no limit), '
                                 f'got {lim!r}.')


@dataclass(frozen=True, eq=False)
class PIDOutput:
    """One PID update for all legs (arrays of shape (n,)).

    Attributes
    ----------
    output_a : ndarray
        ``c^(b)`` [A], not saturated.
    proportional_a, integral_a, derivative_a : ndarray
        The three terms [A]; ``output_a`` is their sum.
    integrating : ndarray of bool
        False where conditional integration held the integral this step.
    """

    output_a: Array
    proportional_a: Array
    integral_a: Array
    derivative_a: Array
    integrating: NDArray[np.bool_]


def pid_leg(e_m: float, e_rate_m_s: float, offset_a: float, dt_s: float, integral_a: float,
            kp: float, ki: float, kd: float, integral_limit_a: float, limit_a: float
            ) -> Tuple[float, float, float, bool]:
    """One leg of the discrete law (module docstring) on checked floats.

    Parameters
    ----------
    e_m, e_rate_m_s : float
        Length error [m] and velocity error [m/s].
    offset_a : float
        Feedforward current [A] (decides conditional integration only).
    dt_s : float
        Step [s], >= 0.
    integral_a : float
        ``I_{k-1}`` [A].
    kp, ki, kd, integral_limit_a : float
        Gains [A/m, A/(m s), A s/m] and the bound on ``|I|`` [A].
    limit_a : float
        Motor current limit ``c_max`` [A].

    Returns
    -------
    proportional_a, integral_a, derivative_a : float
        ``k_p e``, ``I_k`` and ``k_D e'`` [A]; ``c^(b)`` is ``(p + I) + d``.
    integrating : bool
        False where conditional integration held the integral.
    """
    p = kp * e_m
    d = kd * e_rate_m_s
    delta = ki * e_m * dt_s
    # np.clip(x, -lim, lim) on finite x: the same number (sign of zero included).
    trial = min(max(integral_a + delta, -integral_limit_a), integral_limit_a)
    u_trial = offset_a + p + trial + d
    # sgn(delta) = sgn(u_trial), delta != 0 (u_trial != 0 where |u_trial| > limit_a >= 0)
    winding = abs(u_trial) > limit_a and delta != 0.0 and (delta > 0.0) == (u_trial > 0.0)
    return p, (integral_a if winding else trial), d, not winding


class PID:
    """Vectorised PID over ``n`` independent legs (module docstring for the law).

    Parameters
    ----------
    gains : PIDGains
    n : int
        Number of channels (6 legs).
    integral_a : ndarray (n,) of float64, optional
        Where the integral current lives, written in place (the controller passes its
        compiled step's state, so that :meth:`set_gains` clips the integral the step uses);
        default a new zero array.
    """

    def __init__(self, gains: PIDGains, n: int = 6,
                 integral_a: Optional[Array] = None) -> None:
        self._gains = gains
        self._n = int(n)
        if integral_a is None:
            integral_a = np.zeros(self._n)
        elif integral_a.shape != (self._n,) or integral_a.dtype != np.float64:
            raise ValueError(f'integral_a: must be a float64 array of shape ({self._n},), got '
                             f'{integral_a.dtype} {integral_a.shape}')
        self._integral_a = integral_a

    @property
    def gains(self) -> PIDGains:
        """Current gains."""
        return self._gains

    @property
    def integral_a(self) -> Array:
        """Integral term ``I`` per channel [A] (a copy)."""
        return self._integral_a.copy()

    def set_gains(self, gains: PIDGains) -> None:
        """Change the gains; the integral current is kept (bumpless), clipped to the new limit."""
        self._gains = gains
        lim = gains.integral_limit_a
        np.clip(self._integral_a, -lim, lim, out=self._integral_a)

    def reset(self) -> None:
        """Zero the integral."""
        self._integral_a[:] = 0.0

    def _vec(self, x: ArrayLike, name: str) -> Array:
        a = np.asarray(x, dtype=float)
        if a.shape != (self._n,):
            a = np.broadcast_to(a, (self._n,))
        # A finite sum implies finite entries; the exact check only when it is not.
        if not math.isfinite(a.sum()) and not np.isfinite(a).all():
            raise InvalidInputError(f'{name}: must be finite, got {a.tolist()}.')
        return a

    def update(self, error_m: ArrayLike, error_rate_m_s: ArrayLike, dt_s: float,
               offset_a: ArrayLike = 0.0, limit_a: float = math.inf) -> PIDOutput:
        """Advance one control step.

        Parameters
        ----------
        error_m : array_like, (n,)
            Length error ``l^(d) - l`` [m].
        error_rate_m_s : array_like, (n,)
            Velocity error ``v^(d) - v`` [m/s].
        dt_s : float
            Step since the previous update [s], >= 0 (0 leaves the integral unchanged).
        offset_a : array_like, (n,)
            Current added to the output before saturation (the feedforward ``c^(f)``) [A];
            used only to decide conditional integration.
        limit_a : float
            Symmetric saturation of the total current [A].

        Returns
        -------
        PIDOutput

        Raises
        ------
        InvalidInputError
            Non-finite error, rate or offset, or negative / non-finite ``dt_s``.
        """
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise InvalidInputError(f'dt_s: must be finite and >= 0, got {dt_s!r}.')
        e = self._vec(error_m, 'error_m')
        ed = self._vec(error_rate_m_s, 'error_rate_m_s')
        off = self._vec(offset_a, 'offset_a')
        g = self._gains
        n = self._n
        p, i, d = np.empty(n), np.empty(n), np.empty(n)
        integrating = np.empty(n, dtype=bool)
        for k in range(n):
            p[k], i[k], d[k], integrating[k] = pid_leg(
                float(e[k]), float(ed[k]), float(off[k]), float(dt_s), float(self._integral_a[k]),
                g.kp_a_per_m, g.ki_a_per_m_s, g.kd_a_s_per_m, g.integral_limit_a, limit_a)
        self._integral_a[:] = i
        return PIDOutput(output_a=p + i + d, proportional_a=p, integral_a=i, derivative_a=d,
                         integrating=integrating)
