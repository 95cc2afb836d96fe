"""As-built platforms: the nominal design plus manufacturing and assembly errors.

A real platform is never the drawing. This module draws *as-built* parameter sets from a
nominal one and a :class:`ToleranceSpec` (joint positions, payload centre of mass, joint and
screw friction, leg masses, encoder zero offsets), builds the deterministic worst-case
kinematic pattern behind the coupled motions of issue #12, and writes the result as an
ordinary platform YAML file (:func:`stewart_model.params.save_params`) that
:func:`stewart_model.params.load_params` reads back. Nominal, as-built and calibrated
platforms share that one format.

What an as-built file holds
---------------------------
* ``geometry.base_joints_in_world_m`` / ``top_joints_in_platform_m``: the measured-joint form
  (6 x 3 each) = the nominal joints ``B_i``, ``T_i`` plus the drawn errors; the U-joint axes
  are written explicitly as the nominal ones (the hardware's axis, not re-derived from the
  perturbed joints), so only the requested errors change;
* per-leg ``legs.lower/upper.mass_kg`` and inertias (an inertia scales with its body's mass:
  the same shape, denser or lighter), ``joint_friction.spherical_m`` / ``universal_m``,
  ``actuator.screw_friction_coefficient``;
* ``top_assembly.payload.centroid_x_m`` / ``centroid_y_m`` (or, with an inertia override, its
  ``com_in_platform_m`` x and y);
* ``sensors.encoder_offset_m``.

Random numbers: one :class:`numpy.random.Generator` per draw, seeded by ``seed``; every
quantity is drawn in a fixed order whether or not its tolerance is zero, so changing one
tolerance does not change the errors drawn for the others (common random numbers for a
study).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError
from .forward_kinematics import forward_kinematics
from .geometry import Platform, build_platform, default_ujoint_axes
from .dispatch import leg_jacobian, leg_lengths
from .params import PlatformParams, params_from_dict, params_to_dict, save_params

__all__ = [
    'DISTRIBUTIONS',
    'WORST_CASE_PATTERNS',
    'ToleranceSpec',
    'tolerance_spec_from_dict',
    'load_tolerance_spec',
    'draw_as_built',
    'with_measured_joints',
    'static_pose_error',
    'worst_case_joint_errors_m',
    'worst_case_as_built',
    'write_as_built',
]

Array = NDArray[np.float64]

#: ``normal``: each tolerance is one standard deviation; ``uniform``: the half-width (+-).
DISTRIBUTIONS: Tuple[str, ...] = ('normal', 'uniform')

#: Named worst-case patterns: the coupled DOF (index into the pose) and the demanded pose
#: whose coupled motion the pattern maximises (see :func:`worst_case_joint_errors_m`).
WORST_CASE_PATTERNS: Dict[str, Tuple[int, Tuple[float, ...]]] = {
    # the paper's conclusion: 2.5 % coupled surge under the +300 mm heave demand
    'surge_under_heave': (0, (0.0, 0.0, 0.30, 0.0, 0.0, 0.0)),
    # and the coupled sway under the +-13 deg roll demand (its peak)
    'sway_under_roll': (1, (0.0, 0.0, 0.0, math.radians(13.0), 0.0, 0.0)),
}


# ------------------------------------------------------------------------------ spec

@dataclass(frozen=True)
class ToleranceSpec:
    """Tolerances of an as-built platform (all zero: the nominal platform).

    Attributes
    ----------
    distribution : {'normal', 'uniform'}
        ``normal``: each value is one standard deviation; ``uniform``: errors are uniform in
        ``+-value``.
    base_joint_mm : tuple of 3 float
        Error of each spherical-joint centre ``B_i`` per world axis (x, y, z) [mm].
    top_joint_mm : tuple of 3 float
        Error of each universal-joint centre ``T_i`` per platform axis (x, y, z) [mm].
    payload_com_mm : tuple of 2 float
        Error of the payload centroid along platform x and y [mm].
    joint_friction_percent : float
        Relative error of ``c^Sl`` and ``c^Ul``, leg by leg and joint by joint [%].
    screw_friction_percent : float
        Relative error of ``mu^b``, leg by leg [%].
    leg_mass_percent : float
        Relative error of ``m^l`` and ``m^u``, leg by leg; each inertia scales with its
        body's mass [%].
    encoder_offset_mm : float
        Encoder zero offset of each leg (measured = true + offset) [mm].

    Notes
    -----
    In YAML (:func:`load_tolerance_spec`) a joint tolerance is one number (isotropic) or a
    list ``[x, y, z]``, the payload one number (both axes) or ``[x, y]``; missing keys are 0.
    Relative errors are clipped so that no friction coefficient or mass becomes negative.
    """

    distribution: str = 'normal'
    base_joint_mm: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    top_joint_mm: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    payload_com_mm: Tuple[float, float] = (0.0, 0.0)
    joint_friction_percent: float = 0.0
    screw_friction_percent: float = 0.0
    leg_mass_percent: float = 0.0
    encoder_offset_mm: float = 0.0

    def __post_init__(self) -> None:
        if self.distribution not in DISTRIBUTIONS:
            raise ParameterError(f'distribution: {self.distribution!r} is not one of '
                                 f'{", ".join(DISTRIBUTIONS)}.')
        for name, width in (('base_joint_mm', 3), ('top_joint_mm', 3), ('payload_com_mm', 2)):
            object.__setattr__(self, name, _vector(getattr(self, name), name, width))
        for name in ('joint_friction_percent', 'screw_friction_percent', 'leg_mass_percent',
                     'encoder_offset_mm'):
            object.__setattr__(self, name, _tolerance(getattr(self, name), name))

    def to_dict(self) -> Dict[str, Any]:
        """Plain mapping (YAML-ready) that :func:`tolerance_spec_from_dict` reads back."""
        return {f.name: (list(v) if isinstance(v, tuple) else v)
                for f in dataclasses.fields(self) for v in (getattr(self, f.name),)}

    def describe(self) -> str:
        """One line: the spec as ``key=value`` pairs (for file headers and logs)."""
        return ', '.join(f'{k}={v}' for k, v in self.to_dict().items())


def _tolerance(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{name}: expected a number >= 0, got {value!r}.')
    x = float(value)
    if not (math.isfinite(x) and x >= 0.0):
        raise ParameterError(f'{name}: must be finite and >= 0, got {value!r}.')
    return x


def _vector(value: Any, name: str, width: int) -> Tuple[float, ...]:
    """One number (the same on every axis) or ``width`` numbers."""
    if isinstance(value, (list, tuple)):
        if len(value) != width:
            raise ParameterError(f'{name}: expected one number or a list of {width} '
                                 f'(axes {"x, y, z" if width == 3 else "x, y"}), got {value!r}.')
        return tuple(_tolerance(v, f'{name}[{k}]') for k, v in enumerate(value))
    return (_tolerance(value, name),) * width


def tolerance_spec_from_dict(data: Mapping[str, Any]) -> ToleranceSpec:
    """Build a :class:`ToleranceSpec` from a mapping (missing keys are 0).

    Raises
    ------
    ParameterError
        Unknown key (the message lists the valid ones) or a bad value.
    """
    if not isinstance(data, Mapping):
        raise ParameterError(f'tolerance spec: expected a mapping, got {data!r}.')
    names = [f.name for f in dataclasses.fields(ToleranceSpec)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ParameterError(f'{unknown[0]}: unknown key; valid keys are {names}.')
    return ToleranceSpec(**{k: v for k, v in data.items() if v is not None})


def load_tolerance_spec(path: 'str | os.PathLike[str]') -> ToleranceSpec:
    """Read a tolerance spec from YAML (see ``config/tolerances.yaml``).

    Raises
    ------
    ParameterError
        Unreadable file, not UTF-8, not YAML, empty, or a bad key or value (the message
        names the file).
    """
    from .yamlfile import load_yaml_file   # the one reader of input files (names the file)

    path = Path(path)
    data = load_yaml_file(path, 'tolerance spec')
    try:
        return tolerance_spec_from_dict(data)
    except ParameterError as err:
        raise ParameterError(f'{path}: {err}') from None


# ------------------------------------------------------------------------------ drawing

def _set(data: Dict[str, Any], dotted: str, value: Any) -> None:
    node = data
    keys = dotted.split('.')
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value


def _per_leg(values: Array) -> Any:
    """Six values as a per-leg field (a tuple), or one float when all six agree."""
    v = [float(x) for x in values]
    return v[0] if all(x == v[0] for x in v) else tuple(v)


def with_measured_joints(params: PlatformParams, base_joints_world_m: ArrayLike,
                         top_joints_platform_m: ArrayLike,
                         encoder_offsets_m: Optional[ArrayLike] = None) -> PlatformParams:
    """``params`` with measured joint coordinates (and encoder offsets), validated.

    Parameters
    ----------
    params : PlatformParams
        Where every other value comes from; its U-joint axes (explicit, or the default
        ``n0 x z`` of its own joints, :func:`stewart_model.geometry.default_ujoint_axes`)
        are written explicitly, so they stay those of the hardware rather than being
        re-derived from the new joints.
    base_joints_world_m, top_joints_platform_m : array_like, shape (6, 3)
        ``B_i`` in the world frame and ``T_i`` in the platform frame [m].
    encoder_offsets_m : array_like (6,), optional
        ``sensors.encoder_offset_m`` [m]; default: keep those of ``params``.

    Returns
    -------
    PlatformParams
        In the measured-joints format (the calibrated and as-built platforms).
    """
    plat = build_platform(params)
    data = params_to_dict(params)
    B = np.asarray(base_joints_world_m, dtype=float).reshape(6, 3)
    T = np.asarray(top_joints_platform_m, dtype=float).reshape(6, 3)
    g = data['geometry']
    if g.get('ujoint_platform_axes_in_platform') is None:
        # the default axes of the *given* joints, unnormalised: normalised on load exactly
        # as the default is, so a zero error changes no number
        g['ujoint_platform_axes_in_platform'] = default_ujoint_axes(
            plat.base_joints_world, plat.top_joints_platform, plat.neutral_height_m).tolist()
    g['base_joints_in_world_m'] = B.tolist()
    g['top_joints_in_platform_m'] = T.tolist()
    if encoder_offsets_m is not None:
        data['sensors'] = {'encoder_offset_m': _per_leg(np.asarray(encoder_offsets_m, float))}
    return params_from_dict(data)


def _standard(rng: np.random.Generator, distribution: str, shape: Tuple[int, ...]) -> Array:
    """Unit-scale variates: N(0, 1) or U(-1, 1)."""
    if distribution == 'normal':
        return rng.standard_normal(shape)
    return rng.uniform(-1.0, 1.0, shape)


def draw_as_built(nominal: PlatformParams, spec: ToleranceSpec, seed: int) -> PlatformParams:
    """Draw one as-built platform: the nominal parameters plus random errors.

    Parameters
    ----------
    nominal : PlatformParams
        The design (parametric or measured joints; scalar or per-leg values).
    spec : ToleranceSpec
        Tolerances and their distribution.
    seed : int
        Seed of :func:`numpy.random.default_rng`: the same seed and spec give the same
        platform, bit for bit.

    Returns
    -------
    PlatformParams
        Measured-joints format with per-leg values (see the module docstring); writable with
        :func:`write_as_built`.

    Notes
    -----
    Draw order (fixed): ``B`` errors (6, 3), ``T`` errors (6, 3), payload (2), ``c^Sl`` (6),
    ``c^Ul`` (6), ``mu^b`` (6), ``m^l`` (6), ``m^u`` (6), encoder offsets (6). Relative
    errors: ``x_i = x_nom,i (1 + pct/100 z_i)``, clipped at 0.
    """
    rng = np.random.default_rng(int(seed))
    dist = spec.distribution
    z_b = _standard(rng, dist, (6, 3))
    z_t = _standard(rng, dist, (6, 3))
    z_pl = _standard(rng, dist, (2,))
    z_cs, z_cu, z_mu, z_ml, z_mu_up, z_enc = (_standard(rng, dist, (6,)) for _ in range(6))
    plat = build_platform(nominal)
    mm = 1e-3
    B = plat.base_joints_world + z_b * np.asarray(spec.base_joint_mm) * mm
    T = plat.top_joints_platform + z_t * np.asarray(spec.top_joint_mm) * mm
    offsets = plat.encoder_offsets_m + z_enc * spec.encoder_offset_mm * mm
    params = with_measured_joints(nominal, B, T, offsets)
    data = params_to_dict(params)
    pl = plat.per_leg

    rel = _relative_error
    _set(data, 'joint_friction.spherical_m',
         _per_leg(rel(pl.spherical_friction_m, z_cs, spec.joint_friction_percent)))
    _set(data, 'joint_friction.universal_m',
         _per_leg(rel(pl.universal_friction_m, z_cu, spec.joint_friction_percent)))
    _set(data, 'actuator.screw_friction_coefficient',
         _per_leg(rel(pl.screw_friction_coefficient, z_mu, spec.screw_friction_percent)))
    for body, z, nom_m, nom_it, nom_ia in (
            ('lower', z_ml, pl.lower_mass_kg, pl.lower_inertia_transverse_kg_m2,
             pl.lower_inertia_axial_kg_m2),
            ('upper', z_mu_up, pl.upper_mass_kg, pl.upper_inertia_transverse_kg_m2,
             pl.upper_inertia_axial_kg_m2)):
        m = rel(nom_m, z, spec.leg_mass_percent)
        # Same shape, other density: the inertia scales with the mass.
        ratio = np.divide(m, nom_m, out=np.ones(6), where=nom_m > 0.0)
        _set(data, f'legs.{body}.mass_kg', _per_leg(m))
        _set(data, f'legs.{body}.inertia_transverse_kg_m2', _per_leg(nom_it * ratio))
        _set(data, f'legs.{body}.inertia_axial_kg_m2', _per_leg(nom_ia * ratio))
    _shift_payload_com(data, z_pl * np.asarray(spec.payload_com_mm) * mm)
    return params_from_dict(data)


def _relative_error(nom: Array, z: Array, pct: float) -> Array:
    """``nom (1 + pct/100 z)``, clipped at 0 (a relative error of ``pct`` percent per sigma)."""
    return np.maximum(nom * (1.0 + 0.01 * pct * z), 0.0)


def _shift_payload_com(data: Dict[str, Any], d_com: Array) -> None:
    """Shift the top assembly's centre of mass by ``d_com`` (x, y) [m] in the parameters.

    The inertia override's centre of mass if there is one, else the payload's centroid.
    """
    ta = data['top_assembly']
    if ta.get('inertia_override') is not None:
        com = list(ta['inertia_override']['com_in_platform_m'])
        ta['inertia_override']['com_in_platform_m'] = [com[0] + float(d_com[0]),
                                                       com[1] + float(d_com[1]), com[2]]
    else:
        ta['payload']['centroid_x_m'] = float(ta['payload']['centroid_x_m'] + d_com[0])
        ta['payload']['centroid_y_m'] = float(ta['payload']['centroid_y_m'] + d_com[1])


def write_as_built(params: PlatformParams, path: 'str | os.PathLike[str]', *,
                   seed: Optional[int] = None, spec: Optional[ToleranceSpec] = None,
                   pattern: Optional[str] = None, note: Sequence[str] = ()) -> Path:
    """Write an as-built (or calibrated) platform as a platform YAML file.

    Parameters
    ----------
    params : PlatformParams
        From :func:`draw_as_built`, :func:`worst_case_as_built` or
        :func:`stewart_model.calibration.calibrate`.
    path : str or path-like
        File to write.
    seed, spec : int, ToleranceSpec, optional
        How a random draw was made (recorded in the header).
    pattern : str, optional
        The worst-case pattern's name and amplitude, e.g. ``'surge_under_heave, 5.3 mm'``.
    note : sequence of str
        More header lines (e.g. a calibration report's summary).

    Returns
    -------
    Path
        The file; :func:`stewart_model.params.load_params` reads it back exactly, and the
        header says how to regenerate it.
    """
    header = ['As-built platform parameters (stewart_model format; load with load_params).']
    if seed is not None:
        header.append(f'drawn by stewart_model.asbuilt.draw_as_built, seed {int(seed)}')
    if spec is not None:
        header.append(f'tolerance spec: {spec.describe()}')
    if pattern is not None:
        header.append(f'deterministic pattern: {pattern}')
    header.extend(note)
    return save_params(params, path, header)


# ------------------------------------------------------------- kinematic coupling

def static_pose_error(true: Platform, model: Platform, demanded_poses: ArrayLike) -> Array:
    """Pose reached minus pose demanded when the legs servo exactly to the model's lengths.

    The controller (``model``) turns a demanded pose into leg lengths with its own
    kinematics and expects its encoders to read them (``l_model + o_model``); with perfect
    servoing the true legs then have ``l_true = l_model + o_model - o_true`` and the true
    platform sits at ``FK_true(l_true)``. This is the quasi-static, purely kinematic part of
    the coupled motions (dynamics and the PID's residual error add to it in a simulation).

    Parameters
    ----------
    true, model : Platform
        The plant's (as-built) and the controller's platform.
    demanded_poses : array_like, shape (6,) or (N, 6)

    Returns
    -------
    ndarray, shape like ``demanded_poses``
        ``FK_true(...) - pose`` [m, rad].
    """
    P = np.asarray(demanded_poses, dtype=float)
    lengths = leg_lengths(model, P) + model.encoder_offsets_m - true.encoder_offsets_m
    reached = forward_kinematics(true, lengths, initial_pose=P).pose
    return reached - P


def _joint_sensitivity(platform: Platform, pose: Array) -> Array:
    """``d pose / d (B, T)`` (6, 36) at ``pose`` for legs servoed to fixed lengths.

    Lengths held: ``J_pose d pose + G d(B, T) = 0`` with ``G`` rows ``-n_i`` (``B_i``) and
    ``R^T n_i`` (``T_i``), ``J_pose = J diag(I, E(rpy))``. Parameter order: ``B`` (18,
    leg-major x, y, z) then ``T`` (18).
    """
    from .kinematics import inverse_kinematics
    from .rotations import euler_rate_matrix
    kin = inverse_kinematics(platform, pose)
    n = kin.unit_vectors
    G = np.zeros((6, 36))
    for i in range(6):
        G[i, 3 * i:3 * i + 3] = -n[i]
        G[i, 18 + 3 * i:18 + 3 * i + 3] = kin.rotation.T @ n[i]
    J = leg_jacobian(platform, pose).copy()
    J[:, 3:] = J[:, 3:] @ euler_rate_matrix(pose[3:])
    return cast(Array, -np.linalg.solve(J, G))     # float64; the stubs say floating[Any]


def worst_case_joint_errors_m(nominal: Platform, amplitude_mm: float,
                              pattern: str = 'surge_under_heave'
                              ) -> Tuple[Array, Array]:
    """Return joint errors of size ``amplitude_mm`` on every joint that maximise a coupled motion.

    Parameters
    ----------
    nominal : Platform
    amplitude_mm : float
        Size of the error of every one of the 12 joints [mm].
    pattern : str
        A key of :data:`WORST_CASE_PATTERNS`: the coupled DOF ``j`` and the demanded pose
        ``q_d``.

    Returns
    -------
    dB, dT : ndarray, shape (6, 3)
        Errors of ``B_i`` (world) and ``T_i`` (platform) [m].

    Notes
    -----
    Linearised, the coupled motion along DOF ``j`` between the neutral pose and ``q_d`` is
    ``e = (S(q_d) - S(0))_j . delta`` (:func:`_joint_sensitivity`, legs held at the model's
    lengths). Over errors with ``|delta_joint| <= a`` per joint this linear function is
    largest for ``delta_joint = a g_joint / |g_joint|``, ``g`` its gradient: each joint moves
    by the full amplitude along its own gradient block. For the default platform and
    ``surge_under_heave`` the blocks are mostly vertical and their signs alternate between
    the two legs of each pair (docs/MODEL.md); :func:`static_pose_error` gives the exact,
    nonlinear result.
    """
    if pattern not in WORST_CASE_PATTERNS:
        raise ParameterError(f'pattern: {pattern!r} is not one of '
                             f'{", ".join(WORST_CASE_PATTERNS)}.')
    a = _tolerance(amplitude_mm, 'amplitude_mm') * 1e-3
    dof, demand = WORST_CASE_PATTERNS[pattern]
    q = np.asarray(demand, dtype=float)
    grad = (_joint_sensitivity(nominal, q) - _joint_sensitivity(nominal, np.zeros(6)))[dof]
    blocks = grad.reshape(12, 3)
    norms = np.linalg.norm(blocks, axis=1)
    delta = a * blocks / np.where(norms > 0.0, norms, 1.0)[:, None]
    return delta[:6].copy(), delta[6:].copy()


def worst_case_as_built(nominal: PlatformParams, amplitude_mm: float = 5.3,
                        pattern: str = 'surge_under_heave') -> PlatformParams:
    """Return the nominal platform with the named worst-case joint pattern (no other errors).

    ``worst_case_as_built(nominal, 5.3)`` is the case measured for issue #12 (every joint
    5.3 mm off, mostly heights, alternating between legs): about 2.5 % coupled surge under
    the +300 mm heave (``test/model/test_asbuilt.py`` states the number).
    """
    plat = build_platform(nominal)
    dB, dT = worst_case_joint_errors_m(plat, amplitude_mm, pattern)
    return with_measured_joints(nominal, plat.base_joints_world + dB,
                                plat.top_joints_platform + dT)

