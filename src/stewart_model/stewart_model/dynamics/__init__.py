"""Inverse dynamics of the 6-SBU platform: three models behind one interface.

``inverse_dynamics(platform, pose, twist, accel, model)`` returns the six axial
actuator forces ``F`` [N] (force the screw applies to the nut along
``n_i = (T_i - B_i)/l_i``; positive extends the leg) and a breakdown.

Models
------
``rigid``
    Platform only: ``J^T F = W``, with ``W`` the platform's inertial + gravity
    wrench about ``p`` (:func:`platform_wrench`). The paper's CoM-at-``p`` is
    generalised to a CoM offset ``c`` (zero offset reproduces it).
``enhanced``
    The paper's eqs 25-31 (Newton-Euler shortcut), physically consistent:
    slender-rod lower leg pivoting at ``B_i``, point-mass upper leg at
    ``l_a - l^u/2``; the transverse force the leg exchanges with the platform at
    ``T_i`` follows from the moment balance of the *whole* leg about ``B_i``
    (lever arm ``l_a``, D-E2), so it carries the share ``(l_a - l^u/2)/l_a`` of
    the upper leg's transverse load (D-E10) and reacts both joints' friction
    torques (D-E11). Spherical- and universal-joint friction with a regularised
    direction. Linear in ``F``: the 6x6 system of eqs 28 + 30 is assembled and
    solved; the sign of each joint's normal load is fixed by a short re-solve.
``enhanced_paper``
    Eqs 26-27 as printed: the lower leg's moment about ``B_i`` divided by the
    lever arm ``l_a - l^u`` (``B_i`` to the nut), the upper leg's whole load
    passed to the platform at ``T_i``, U-joint friction only as a platform
    torque. Kept for comparison with the paper (docs/MODEL.md, D-E2).
``exact``
    Multibody inverse dynamics by Kane's method with the platform twist as
    generalised speeds: platform + per leg a lower body (rotating about
    ``B_i``) and an upper body (sliding along the leg with the same angular
    velocity), general CoM distances and axisymmetric inertias, the leg spin
    imposed by the U-joint, Coulomb friction torques at both joints whose
    magnitudes ``c |reaction|`` come from a per-leg Newton-Euler solve, iterated
    to a fixed point.

Conventions
-----------
World frame, z up, gravity ``-g e_z``. Twist ``(v_p, omega)`` and accel
``(a_p, omega_dot)`` in world axes, ``p`` the platform reference point. A
generalised force ``Q`` (6,) is conjugate to the twist: its power is
``Q . twist``; a force ``f`` applied at a point with partial velocity ``J_v``
contributes ``J_v^T f``. Wrenches are ``(force, moment about p)``.

Actuator (rotor + screw) inertia and screw friction are not part of any model
here; :mod:`stewart_model.actuator` adds them identically for all three.

Implementation
--------------
One module per model: :mod:`.common` (what they share: leg constants, the top assembly,
friction directions, solves, :class:`ForceBreakdown`), :mod:`.rigid`, :mod:`.enhanced`,
:mod:`.exact` (with the state terms the plant shares) and :mod:`.energy`; this module is the
interface. As in :mod:`stewart_model.kinematics`, each equation is written once in a per-leg
kernel that runs on numpy arrays (samples, legs, stacks of twists; one sample is a batch of
one) and compiled on one leg's floats (:mod:`stewart_model.kernels`); see
docs/PERFORMANCE.md.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..geometry import Platform
from ..kinematics import (CHUNK_SAMPLES, Groups, LegKinematics, accel_kernel, as_accels,
                          as_poses, as_twists, kin_constants, pose_array, sample_parts,
                          unbatch, velocity_kernel)
from .common import (ForceBreakdown, dyn_constants, platform_kernel, platform_world_inertia,
                     platform_wrench,
                     regularised_direction, regularised_sign, wrench_array)
from .energy import mechanical_energy
from .enhanced import enhanced_solve
from .exact import (FRICTION_ATOL_N, FRICTION_MAX_ITERATIONS, FRICTION_RTOL, ExactTerms,
                    exact_friction_generalised_force, exact_generalised_inertia_force,
                    exact_joint_reactions, exact_solve, exact_state, exact_terms)
from .rigid import rigid_forces

__all__ = [
    'MODELS',
    'ForceBreakdown',
    'ExactTerms',
    'inverse_dynamics',
    'platform_wrench',
    'exact_terms',
    'exact_generalised_inertia_force',
    'exact_joint_reactions',
    'exact_friction_generalised_force',
    'mechanical_energy',
    'regularised_sign',
    'regularised_direction',
    'FRICTION_RTOL',
    'FRICTION_ATOL_N',
    'FRICTION_MAX_ITERATIONS',
]

Array = NDArray[np.float64]

MODELS: Tuple[str, ...] = ('rigid', 'enhanced', 'enhanced_paper', 'exact')
"""Valid values of ``model`` in :func:`inverse_dynamics`."""


# ------------------------------------------------------------------------- interface

def _levels(platform: Platform, P: Array, V: Array, A: Array, motion: bool,
            kin: Optional[LegKinematics], block: Tuple[int, int]
            ) -> Tuple[Any, Groups, Optional[Groups], Optional[Groups]]:
    """Rotation entries and pose (and velocity, accel) levels of samples ``block`` of (N, 6).

    From ``kin`` when given and the block is its whole batch, else computed directly: for
    batches, recomputing a block is cheaper than slicing full-batch arrays out of the CPU
    cache, and the kernels and block boundaries are the same, so the numbers are too.
    """
    i, j = block
    if kin is not None and (i, j) == (0, P.shape[0]):
        R, pose = kin.level('rotation'), kin.level('pose')
        if not motion:
            return R, pose, None, None
        return R, pose, kin.level('velocity'), kin.level('accel')
    R, pose = pose_array(kin_constants(platform), P[i:j], motion)
    if not motion:
        return R, pose, None, None
    v = sample_parts(V[i:j])
    vel = velocity_kernel(pose, *v)
    return R, pose, vel, accel_kernel(pose, vel, *v[3:], *sample_parts(A[i:j]))


def _inputs_of(kin: LegKinematics, platform: Platform, pose: ArrayLike, twist: ArrayLike,
               accel: ArrayLike) -> Tuple[Array, Array, Array, Tuple[int, ...]]:
    """Return the checked inputs of ``kin``, verified to be ``pose``, ``twist``, ``accel``."""
    if not isinstance(kin, LegKinematics) or kin.platform is not platform:
        raise InvalidInputError('kinematics: must be the LegKinematics of this platform '
                                '(from inverse_kinematics).')
    P, V = kin._P, kin._V
    A = kin._A if kin._A is not None else np.zeros_like(P)
    for name, given, used in (('pose', pose, P), ('twist', twist, V), ('accel', accel, A)):
        x = np.asarray(given, dtype=float)
        if x.size != used.size or x.tobytes() != used.tobytes():
            raise InvalidInputError(f'kinematics: was computed for a different {name} than '
                                    'the one given.')
    return P, V, A, kin._lead


def _id_block(platform: Platform, model: str, P: Array, V: Array, A: Array,
              kin: Optional[LegKinematics], block: Tuple[int, int]
              ) -> Tuple[Array, Array, Array, Array, int]:
    """Rigid or enhanced inverse dynamics of the samples ``block`` of batches (N, 6).

    Returns ``F``, ``F`` without friction, the rigid ``F``, the top-joint axial
    force and the number of (re-)solves.
    """
    dc = dyn_constants(platform)
    rigid = model == 'rigid'
    R, pose, vel, acc = _levels(platform, P, V, A, not rigid, kin, block)
    Vb, Ab = V[block[0]:block[1]], A[block[0]:block[1]]
    v = sample_parts(Vb)
    W = wrench_array(platform_kernel(R, v[3], v[4], v[5], dc, platform_world_inertia,
                                     sample_parts(Ab)))
    if rigid:
        F = rigid_forces(pose, W)
        return F, F, F, F, 0
    assert vel is not None and acc is not None      # motion levels were asked for
    return enhanced_solve(pose, vel, acc, v[3:], W, dc, model == 'enhanced_paper')


def inverse_dynamics(platform: Platform, pose: ArrayLike, twist: ArrayLike, accel: ArrayLike,
                     model: str = 'enhanced', *,
                     kinematics: Optional[LegKinematics] = None) -> ForceBreakdown:
    """Axial leg forces for a demanded platform motion.

    Parameters
    ----------
    platform : Platform
    pose : array_like, shape (6,) or (N, 6)
        ``(x, y, z, roll, pitch, yaw)`` [m, rad], ``z`` heave from ``z_p0``.
    twist : array_like, shape as ``pose``
        ``(v_p, omega)`` world [m/s, rad/s].
    accel : array_like, shape as ``pose``
        ``(a_p, omega_dot)`` world [m/s^2, rad/s^2].
    model : {'rigid', 'enhanced', 'enhanced_paper', 'exact'}
        See the module docstring.
    kinematics : LegKinematics, optional
        ``inverse_kinematics(platform, pose, twist, accel)`` already computed by
        the caller (e.g. for the actuator's rates): its levels are reused instead
        of recomputed. It is checked to belong to this platform and these inputs.

    Returns
    -------
    ForceBreakdown
        Forces with leading shape of ``pose``.

    Raises
    ------
    InvalidInputError
        Unknown model (the message lists the valid ones), bad shape, NaN/inf,
        or ``kinematics`` of other inputs.
    SingularConfigurationError
        The leg Jacobian is singular at the pose.
    ConvergenceError
        ``exact``: the friction fixed point did not converge.

    Notes
    -----
    ``rigid``: ``J^T F = W`` (eqs 28, 30 without leg terms). ``enhanced``,
    ``enhanced_paper``: eqs 25-31 as interpreted in docs/MODEL.md
    (:func:`enhanced_kernel`). ``exact``: Kane's equations
    ``J_l^T F = Q_inertia - Q_friction``.
    """
    P, V, A, lead = _id_inputs(platform, model, pose, twist, accel, kinematics)

    def sh(a: Array) -> Array:
        return unbatch(a, lead)

    if model == 'exact':
        return _exact_breakdown(platform, P, V, A, sh)

    F, F_nf, F_r, top, passes = _id_blocks(platform, model, P, V, A, kinematics)
    return ForceBreakdown(model=model, axial_force_n=sh(F), platform_n=sh(F_r),
                          legs_n=sh(F_nf - F_r), friction_n=sh(F - F_nf),
                          top_joint_axial_force_n=sh(top),
                          top_joint_force_on_platform_n=None, base_joint_force_on_leg_n=None,
                          friction_iterations=int(passes))


def _id_inputs(platform: Platform, model: str, pose: ArrayLike, twist: ArrayLike,
               accel: ArrayLike, kinematics: Optional[LegKinematics]
               ) -> Tuple[Array, Array, Array, Tuple[int, ...]]:
    """Return :func:`inverse_dynamics`' checked inputs ``(P, V, A, lead)``, model first.

    From ``kinematics`` when given (verified to be these inputs).
    """
    if model not in MODELS:
        raise InvalidInputError(f'model: unknown model {model!r}; valid models are '
                                f'{", ".join(repr(m) for m in MODELS)}.')
    if kinematics is not None:
        return _inputs_of(kinematics, platform, pose, twist, accel)
    P, lead = as_poses(pose)
    V = as_twists(twist, P)
    A = as_accels(accel, P)
    return P, V, A, lead


def _exact_breakdown(platform: Platform, P: Array, V: Array, A: Array,
                     sh: Callable[[Array], Array]) -> ForceBreakdown:
    """Return the ``exact`` model's :class:`ForceBreakdown` (``sh``: the leading shape back)."""
    res = _blocked_exact(platform, P, V, A)
    return ForceBreakdown(
        model='exact', axial_force_n=sh(res['F']), platform_n=sh(res['platform']),
        legs_n=sh(res['legs']), friction_n=sh(res['friction']),
        top_joint_axial_force_n=sh(res['top_axial']),
        top_joint_force_on_platform_n=sh(-res['f_top']),
        base_joint_force_on_leg_n=sh(res['f_base']),
        friction_iterations=int(res['iterations']))


def _id_blocks(platform: Platform, model: str, P: Array, V: Array, A: Array,
               kinematics: Optional[LegKinematics]) -> Tuple[Array, Array, Array, Array, int]:
    """:func:`_id_block` of a batch (N, 6) in blocks of ``CHUNK_SAMPLES``, joined.

    Returns ``(F, F without friction, F of the platform, top-joint axial force, passes)``.
    """
    N = P.shape[0]
    parts = [_id_block(platform, model, P, V, A, kinematics, (i, min(i + CHUNK_SAMPLES, N)))
             for i in range(0, N, CHUNK_SAMPLES)]
    if parts:
        F, F_nf, F_r, top = (np.concatenate([q[k] for q in parts]) for k in range(4))
    else:
        F = F_nf = F_r = top = np.zeros((0, 6))
    return F, F_nf, F_r, top, max((q[4] for q in parts), default=0)


def _blocked_exact(platform: Platform, P: Array, V: Array, A: Array) -> Dict[str, Any]:
    """Exact inverse dynamics of batches (N, 6), in sample blocks."""
    N = P.shape[0]
    parts = [exact_solve(exact_state(platform, P[i:i + CHUNK_SAMPLES], V[i:i + CHUNK_SAMPLES]),
                         A[i:i + CHUNK_SAMPLES]) for i in range(0, N, CHUNK_SAMPLES)]
    if not parts:
        z = np.zeros((0, 6))
        return {'F': z, 'platform': z, 'legs': z, 'friction': z, 'top_axial': z,
                'f_base': np.zeros((0, 6, 3)), 'f_top': np.zeros((0, 6, 3)), 'iterations': 0}
    out = {k: np.concatenate([q[k] for q in parts]) for k in parts[0] if k != 'iterations'}
    out['iterations'] = max(q['iterations'] for q in parts)
    return out


