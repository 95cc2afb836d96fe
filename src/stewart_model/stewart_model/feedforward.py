"""Feedforward of one demanded sample in one call: IK, axial forces and motor currents.

What a 1 kHz controller needs per step, ``inverse_kinematics`` + ``inverse_dynamics`` +
``motor_current`` (eqs 15-37), computed by the same kernels compiled
(:mod:`stewart_model._compiled`) instead of through three interpreted calls: a few
microseconds instead of ~0.2 ms. ``exact`` takes the interpreted inverse dynamics (its
friction fixed point is not compiled). ``test/model/test_feedforward.py`` holds every field
equal to the three public calls.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .actuator import motor_current
from .dynamics import MODELS, inverse_dynamics
from .errors import InvalidInputError, SingularConfigurationError
from .geometry import Platform

__all__ = ['Feedforward', 'FEEDFORWARD_MODELS', 'feedforward']

Array = NDArray[np.float64]

#: ``none`` (kinematics only, zero force and current) and the inverse-dynamics models.
FEEDFORWARD_MODELS = ('none',) + tuple(MODELS)


@dataclass(frozen=True, eq=False)
class Feedforward:
    """Demanded leg motion, forces and currents of one sample (arrays (6,), SI).

    Attributes
    ----------
    lengths_m, length_rates_m_s, length_accels_m_s2 : ndarray (6,)
        Actuated leg lengths [m], rates [m/s] and accelerations [m/s^2].
    leg_spin_accels_rad_s2 : ndarray (6,)
        Angular acceleration of each lower leg about its axis [rad/s^2] (eq 36).
    jacobian : ndarray (6, 6)
        Leg Jacobian, rows ``[n_i, r_i x n_i]`` (``l' = J twist``).
    jacobian_condition : float
        Its 2-norm condition number (inf if singular).
    axial_force_n : ndarray (6,)
        Axial force of each screw on its nut [N] (zero for ``none``).
    current_a : ndarray (6,)
        Motor current for that force and motion [A], not limited (zero for ``none``).
    model : str
    """

    lengths_m: Array
    length_rates_m_s: Array
    length_accels_m_s2: Array
    leg_spin_accels_rad_s2: Array
    jacobian: Array
    jacobian_condition: float
    axial_force_n: Array
    current_a: Array
    model: str


_CONSTANTS: 'weakref.WeakKeyDictionary[Platform, Tuple[Array, Array]]' = (
    weakref.WeakKeyDictionary())


def _constants(platform: Platform) -> Tuple[Array, Array]:
    c = _CONSTANTS.get(platform)
    if c is None:
        from . import _compiled
        c = _CONSTANTS[platform] = (_compiled.leg_table(platform),
                                    _compiled.pack_feedforward_constants(platform))
    return c


def _vec6(x: ArrayLike, name: str) -> Array:
    # A fresh writable copy: the compiled function has one signature (a read-only or strided
    # array would make numba compile another one, seconds, in the caller's process).
    a = np.array(x, dtype=float)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise InvalidInputError(f'{name}: expected 6 finite values, got {x!r}.')
    return a


def feedforward(platform: Platform, pose: ArrayLike, twist: ArrayLike, accel: ArrayLike,
                model: str = 'enhanced') -> Feedforward:
    """Leg kinematics, axial forces and motor currents for one demanded sample.

    Parameters
    ----------
    platform : Platform
    pose, twist, accel : array_like, shape (6,)
        Demanded ``(x, y, z, roll, pitch, yaw)`` [m, rad] (``z`` heave from ``z_p0``),
        world twist [m/s, rad/s] and acceleration [m/s^2, rad/s^2].
    model : {'none', 'rigid', 'enhanced', 'enhanced_paper', 'exact'}

    Returns
    -------
    Feedforward

    Raises
    ------
    InvalidInputError
        Unknown model, bad shape or non-finite input.
    SingularConfigurationError
        A 6x6 system of the model is singular at the pose.
    """
    if model not in FEEDFORWARD_MODELS:
        raise InvalidInputError(f'model: {model!r} is not one of {FEEDFORWARD_MODELS}.')
    P, V, A = _vec6(pose, 'pose'), _vec6(twist, 'twist'), _vec6(accel, 'accel')
    from . import _compiled
    legs, consts = _constants(platform)
    code = _compiled.FEEDFORWARD_MODELS.index(model) if model != 'exact' else 0
    lengths, rates, accels, spin, J, cond, force, current, ok = _compiled.feedforward(
        P, V, A, legs, consts, code)
    if not ok:
        raise SingularConfigurationError(
            f'feedforward ({model}): the 6x6 system is singular at pose {P.tolist()}.')
    if model == 'exact':
        force = np.asarray(inverse_dynamics(platform, P, V, A, 'exact').axial_force_n, float)
        current = motor_current(platform, force, rates, accels, spin).current_a
    return Feedforward(lengths_m=lengths, length_rates_m_s=rates, length_accels_m_s2=accels,
                       leg_spin_accels_rad_s2=spin, jacobian=J,
                       jacobian_condition=float(cond), axial_force_n=force,
                       current_a=current, model=model)
