"""Kinematic calibration: joint positions and encoder offsets from leg lengths and tracked poses.

Data: ``N`` samples of the six encoder readings ``m_k`` (measured leg lengths) and the pose
``q_k`` of the platform measured externally (a laser tracker or a camera system), both in the
world frame of the model. Unknowns ``theta`` (42): the spherical-joint centres ``B_i`` (6 x 3,
world), the universal-joint centres ``T_i`` (6 x 3, platform frame) and the encoder zero
offsets ``o_i`` (6; reading = true actuated length + offset, as the plant's sensors).

Model and residual (eq 24 with the encoder offset)::

    r_ki(theta) = |p_k + R_k T_i - B_i| + o_i - m_ki,        k = 1..N, i = 1..6

solved by nonlinear least squares (:func:`scipy.optimize.least_squares`, Levenberg-Marquardt)
from the nominal platform, with the analytic Jacobian

    dr_ki/dB_i = -n_ki,   dr_ki/dT_i = R_k^T n_ki,   dr_ki/do_i = 1,

``n_ki`` the unit leg vector (``test/model/test_calibration.py`` checks it against finite
differences). Each residual depends on one leg's seven parameters only, so the Jacobian is
block diagonal: its singular values are those of the six (N x 7) leg blocks together, and the
identifiability of each leg is read from its own block (:class:`LegIdentifiability`).

What is identifiable
--------------------
* With poses that rotate the platform about at least two axes and translate it, all 42
  parameters are (the world frame is fixed by the tracker, the platform frame by the
  tracker's body frame, so there is no gauge freedom).
* Translations only (``R_k = I``): ``r`` depends on ``T_i - B_i`` only; moving ``B_i`` and
  ``T_i`` together is unobservable (3 directions per leg).
* Heave only (``p_k = (0, 0, z_k)``, ``R_k = I``): in addition, turning the horizontal part
  of ``T_i - B_i`` about the vertical keeps every length (4 directions per leg, rank 18 of
  42). :func:`calibrate` reports such directions in parameter terms.

The excitation (:func:`excitation_poses`, :data:`EXCITATION_SINES`) moves all six DOFs at
once on distinct frequencies, inside the strokes with a margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .asbuilt import with_measured_joints
from .errors import InvalidInputError, ParameterError, UnreachablePoseError
from .geometry import Platform, build_platform
from .kinematics import check_workspace, leg_lengths
from .params import PlatformParams
from .rotations import rotation_matrix, rpy_from_matrix

__all__ = [
    'PARAMETER_NAMES',
    'EXCITATION_PERIOD_S',
    'EXCITATION_SINES',
    'EXCITATION_DESIGNS',
    'CalibrationData',
    'LegIdentifiability',
    'CalibrationReport',
    'CalibrationResult',
    'parameter_vector',
    'residuals_m',
    'identification_jacobian',
    'simulate_measurements',
    'calibrate',
    'compare_with_truth',
    'excitation_sines',
    'excitation_trajectory',
    'excitation_poses',
]

Array = NDArray[np.float64]

#: Names of the 42 identified parameters, in the order of the parameter vector:
#: ``B[i].x..z`` (world, leg 0..5), ``T[i].x..z`` (platform frame), ``offset[i]``.
PARAMETER_NAMES: Tuple[str, ...] = (
    tuple(f'B[{i}].{a}' for i in range(6) for a in 'xyz')
    + tuple(f'T[{i}].{a}' for i in range(6) for a in 'xyz')
    + tuple(f'offset[{i}]' for i in range(6)))

#: Period of the excitation trajectory [s]: every component below makes whole cycles in it.
EXCITATION_PERIOD_S = 60.0

#: The excitation of all six DOFs: ``(dof, amplitude, cycles per period, phase_rad, offset)``
#: with amplitude and offset in m (x, y, z) or rad (roll, pitch, yaw). Distinct whole
#: numbers of cycles make the six components uncorrelated over one period, so the poses cover
#: combinations of all DOFs; the heave offset uses the room above the neutral pose (the
#: stroke is centred on the paper's demands, not on the neutral pose). Amplitudes and phases
#: were chosen for the default platform by a random search maximising the smallest singular
#: value of the identification Jacobian (the weak direction, see docs/MODEL.md) with every
#: DOF moving at least 0.05 m or 5 deg and >= 10 mm from the stroke ends (a test checks it);
#: peaks 0.13 m/s and 0.09 rad/s (5 deg/s).
EXCITATION_SINES: Tuple[Tuple[int, float, int, float, float], ...] = (
    (0, 0.30, 4, 0.0, 0.0),
    (1, 0.08, 5, 1.13, 0.0),
    (2, 0.06, 3, 0.6, 0.05),
    (3, math.radians(6.0), 7, 2.41, 0.0),
    (4, math.radians(5.5), 8, 0.29, 0.0),
    (5, math.radians(8.0), 6, 2.56, 0.0),
)

#: Designs of :func:`excitation_poses`.
EXCITATION_DESIGNS: Tuple[str, ...] = ('optimal', 'trajectory')


# ------------------------------------------------------------------------------ data

@dataclass(frozen=True, eq=False)
class CalibrationData:
    """Samples for the calibration (arrays (N, 6)).

    Attributes
    ----------
    measured_lengths_m : ndarray (N, 6)
        Encoder readings of the six legs [m] (true actuated length + offset, quantised).
    poses : ndarray (N, 6)
        Measured platform poses ``(x, y, z, roll, pitch, yaw)`` [m, rad] (``z`` heave from
        ``z_p0`` of the nominal platform, as everywhere in the model).
    """

    measured_lengths_m: Array
    poses: Array

    def __post_init__(self) -> None:
        m = np.array(self.measured_lengths_m, dtype=float)
        q = np.array(self.poses, dtype=float)
        if m.ndim != 2 or m.shape[1] != 6 or q.shape != m.shape:
            raise InvalidInputError(f'CalibrationData: expected measured_lengths_m and poses of '
                                    f'equal shape (N, 6), got {m.shape} and {q.shape}.')
        if not (np.isfinite(m).all() and np.isfinite(q).all()):
            raise InvalidInputError('CalibrationData: all values must be finite.')
        m.flags.writeable = False
        q.flags.writeable = False
        object.__setattr__(self, 'measured_lengths_m', m)
        object.__setattr__(self, 'poses', q)

    @property
    def samples(self) -> int:
        """Number of samples ``N``."""
        return int(self.poses.shape[0])


def simulate_measurements(true: Platform, poses: ArrayLike, *,
                          tracker_position_noise_m: float = 0.0,
                          tracker_angle_noise_rad: float = 0.0,
                          encoder_quantum_m: float = 0.0, length_noise_m: float = 0.0,
                          seed: int = 0) -> CalibrationData:
    """Calibration data of a known platform: what the encoders and the tracker would report.

    Parameters
    ----------
    true : Platform
        The (as-built) platform measured, with its encoder offsets.
    poses : array_like (N, 6)
        True poses [m, rad].
    tracker_position_noise_m : float
        Standard deviation of the tracker's position error per axis [m].
    tracker_angle_noise_rad : float
        Standard deviation of its orientation error per axis, a small rotation about the
        world axes applied to the true orientation [rad].
    encoder_quantum_m : float
        Encoder resolution (screw lead / counts) [m]; 0 = ideal. Readings are rounded to it
        as :class:`stewart_sim.plant.core.PlantCore` does.
    length_noise_m : float
        Standard deviation of additive reading noise [m].
    seed : int
        Seed of the noise generator.

    Returns
    -------
    CalibrationData
    """
    P = np.array(poses, dtype=float).reshape(-1, 6)
    rng = np.random.default_rng(int(seed))
    readings = leg_lengths(true, P) + true.encoder_offsets_m
    if encoder_quantum_m > 0.0:
        readings = np.round(readings / encoder_quantum_m) * encoder_quantum_m
    if length_noise_m > 0.0:
        readings = readings + rng.normal(0.0, length_noise_m, readings.shape)
    measured = P.copy()
    if tracker_position_noise_m > 0.0:
        measured[:, :3] += rng.normal(0.0, tracker_position_noise_m, (P.shape[0], 3))
    if tracker_angle_noise_rad > 0.0:
        rot = _rotvec_matrix(rng.normal(0.0, tracker_angle_noise_rad, (P.shape[0], 3)))
        measured[:, 3:] = rpy_from_matrix(rot @ rotation_matrix(P[:, 3:]))
    return CalibrationData(readings, measured)


def _rotvec_matrix(v: Array) -> Array:
    """Rotation matrices (N, 3, 3) of rotation vectors (N, 3) (Rodrigues)."""
    th = np.linalg.norm(v, axis=-1)[:, None, None]
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K = K - np.swapaxes(K, -1, -2)
    safe = np.where(th > 0.0, th, 1.0)
    a = np.where(th > 0.0, np.sin(safe) / safe, 1.0)
    b = np.where(th > 0.0, (1.0 - np.cos(safe)) / safe ** 2, 0.5)
    return np.eye(3) + a * K + b * (K @ K)


# ------------------------------------------------------------------------ the model

def parameter_vector(platform: Platform) -> Array:
    """``theta`` (42,) of a platform: ``B`` (world), ``T`` (platform frame), offsets [m]."""
    return np.concatenate([platform.base_joints_world.ravel(),
                           platform.top_joints_platform.ravel(), platform.encoder_offsets_m])


def _split(theta: Array) -> Tuple[Array, Array, Array]:
    return theta[:18].reshape(6, 3), theta[18:36].reshape(6, 3), theta[36:42]


def _legs(theta: Array, p: Array, R: Array) -> Tuple[Array, Array]:
    """Leg vectors ``d = p + R T - B`` (N, 6, 3) and lengths (N, 6)."""
    B, T, _ = _split(theta)
    d = p[:, None, :] + np.einsum('nij,lj->nli', R, T) - B[None]
    return d, np.linalg.norm(d, axis=-1)


def _pose_parts(poses: Array, neutral_height_m: float) -> Tuple[Array, Array]:
    p = poses[:, :3].copy()
    p[:, 2] += neutral_height_m
    return p, rotation_matrix(poses[:, 3:])


def residuals_m(theta: ArrayLike, data: CalibrationData, neutral_height_m: float) -> Array:
    """Calibration residuals, eq 24 with the encoder offset.

    Parameters
    ----------
    theta : array_like (42,)
        ``B`` (world, leg-major x, y, z), ``T`` (platform frame), offsets [m]
        (:data:`PARAMETER_NAMES`).
    data : CalibrationData
    neutral_height_m : float
        ``z_p0``: the poses' ``z`` is heave from it [m].

    Returns
    -------
    ndarray (6 N,)
        ``r_ki = |p_k + R_k T_i - B_i| + o_i - m_ki`` [m], sample-major (index ``6 k + i``).
    """
    th = np.asarray(theta, dtype=float)
    p, R = _pose_parts(data.poses, neutral_height_m)
    _, length = _legs(th, p, R)
    return (length + th[36:42] - data.measured_lengths_m).ravel()


def identification_jacobian(theta: ArrayLike, data: CalibrationData,
                            neutral_height_m: float) -> Array:
    """Jacobian of :func:`residuals_m` with respect to ``theta``, analytic.

    Returns
    -------
    ndarray (6 N, 42)
        Row ``6 k + i``: ``-n_ki`` in the columns of ``B_i``, ``R_k^T n_ki`` in those of
        ``T_i``, 1 in that of ``o_i``, zero elsewhere (block diagonal by leg), ``n_ki`` the
        unit leg vector [m/m].
    """
    th = np.asarray(theta, dtype=float)
    p, R = _pose_parts(data.poses, neutral_height_m)
    d, length = _legs(th, p, R)
    n = d / length[..., None]                                    # (N, 6, 3)
    N = data.samples
    J = np.zeros((N, 6, 42))
    rt_n = np.einsum('nji,nlj->nli', R, n)                       # R^T n, (N, 6, 3)
    for i in range(6):
        J[:, i, 3 * i:3 * i + 3] = -n[:, i]
        J[:, i, 18 + 3 * i:18 + 3 * i + 3] = rt_n[:, i]
        J[:, i, 36 + i] = 1.0
    return J.reshape(6 * N, 42)


def _leg_columns(i: int) -> List[int]:
    return [3 * i, 3 * i + 1, 3 * i + 2, 18 + 3 * i, 18 + 3 * i + 1, 18 + 3 * i + 2, 36 + i]


# ------------------------------------------------------------------------- results

@dataclass(frozen=True, eq=False)
class LegIdentifiability:
    """SVD of one leg's block of the identification Jacobian (its 7 parameters).

    Attributes
    ----------
    leg : int
        0..5 (paper 1..6).
    singular_values : ndarray (7,)
        Descending, dimensionless (metres of residual per metre of parameter).
    rank : int
        Singular values above ``rank_rtol * max`` (of the whole Jacobian).
    unobservable : list of str
        A basis of the directions with singular values below that tolerance, in parameter
        terms: first the recognised families (``'B[0], T[0] moved together along x'``,
        ``'T[0] turned about the vertical through B[0]'``, ``'offset[0] traded against B[0]
        along the leg'``, ...), then whatever they do not span as combinations of this leg's
        parameters in reduced row echelon form (e.g. ``'B[0].x + T[0].x'``).
    weakest : str
        The right singular vector of the smallest singular value (unit length, components
        above 0.05 listed), e.g. ``'0.71 offset[0] - 0.41 B[0].z ...'``: the combination the
        data determine worst.
    """

    leg: int
    singular_values: Array
    rank: int
    unobservable: List[str]
    weakest: str


@dataclass(frozen=True, eq=False)
class CalibrationReport:
    """How well the data determined the parameters.

    Attributes
    ----------
    samples : int
    residual_rms_m, residual_max_m : float
        RMS and max ``|r|`` at the solution [m].
    initial_residual_rms_m : float
        RMS at the start (the nominal joints and offsets) [m].
    singular_values : ndarray (42,)
        Singular values of the identification Jacobian at the solution, descending,
        dimensionless (m of residual per m of parameter; every parameter is a length).
    rank : int
        Number above ``rank_rtol * max`` (42 = every parameter identifiable).
    rank_rtol : float
        The relative tolerance used.
    condition_number : float
        ``max / min`` singular value (inf when a direction is not identifiable at all).
    legs : list of LegIdentifiability
        Per-leg SVD and the unobservable directions named in parameter terms.
    parameter_std_m : ndarray (42,)
        A-posteriori standard deviation of each parameter, ``s sqrt(diag (J^T J)^+)`` with
        ``s^2 = sum r^2 / (6 N - rank)`` [m] (the unobservable directions are left out: a
        rank-deficient fit reports only what it determined).
    noise_estimate_m : float
        ``s``, the residual standard deviation the fit implies [m].
    iterations : int
        Function evaluations of the solver.
    """

    samples: int
    residual_rms_m: float
    residual_max_m: float
    initial_residual_rms_m: float
    singular_values: Array
    rank: int
    rank_rtol: float
    condition_number: float
    legs: List[LegIdentifiability]
    parameter_std_m: Array
    noise_estimate_m: float
    iterations: int

    @property
    def full_rank(self) -> bool:
        """All 42 parameters identifiable from this data."""
        return self.rank == len(PARAMETER_NAMES)

    @property
    def unobservable(self) -> List[str]:
        """Every unobservable direction of every leg (empty when full rank)."""
        return [u for leg in self.legs for u in leg.unobservable]

    def summary(self) -> str:
        """Summarise the result in a few lines, for a log or a file header."""
        lines = [f'calibration: {self.samples} samples, residual RMS '
                 f'{self.residual_rms_m * 1e6:.3g} um (max {self.residual_max_m * 1e6:.3g} um, '
                 f'start {self.initial_residual_rms_m * 1e3:.3g} mm)',
                 f'identification Jacobian: rank {self.rank} of {len(PARAMETER_NAMES)} '
                 f'(rtol {self.rank_rtol:g}), condition number {self.condition_number:.4g}, '
                 f'singular values {self.singular_values[0]:.4g} .. '
                 f'{self.singular_values[-1]:.4g}']
        if self.unobservable:
            lines.append('unobservable: ' + '; '.join(self.unobservable))
        return '\n'.join(lines)


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Calibrated platform and the report.

    Attributes
    ----------
    params : PlatformParams
        The nominal parameters with the identified joints (measured-joints format) and
        encoder offsets; write it with :func:`stewart_model.asbuilt.write_as_built`.
    platform : Platform
        ``build_platform(params)``.
    theta : ndarray (42,)
        Identified parameter vector (:data:`PARAMETER_NAMES`).
    report : CalibrationReport
    """

    params: PlatformParams
    platform: Platform
    theta: Array
    report: CalibrationReport


def _combination(v: Array, names: Sequence[str], tol: float) -> str:
    """``v`` as ``'1 a - 0.5 b'`` (components above ``tol``; coefficient 1 written as nothing)."""
    terms = []
    for x, name in zip(v.tolist(), names):
        if abs(x) <= tol:
            continue
        mag = abs(x)
        coeff = '' if abs(mag - 1.0) < 1e-6 else f'{mag:.3g} '
        terms.append(('- ' if x < 0 else '+ ') + coeff + name)
    text = ' '.join(terms)
    return text[2:] if text.startswith('+ ') else '-' + text[1:] if text else '0'


def _rref_directions(null: Array, names: Sequence[str], tol: float = 1e-9) -> List[str]:
    """Write a basis (7, k) in reduced row echelon form, each vector as a readable sum."""
    A = null.T.copy()                                     # (k, 7)
    k, m = A.shape
    row = 0
    for col in range(m):
        if row >= k:
            break
        piv = row + int(np.argmax(np.abs(A[row:, col])))
        if abs(A[piv, col]) < 1e-8:
            continue
        A[[row, piv]] = A[[piv, row]]
        A[row] /= A[row, col]
        for r in range(k):
            if r != row:
                A[r] -= A[r, col] * A[row]
        row += 1
    return [_combination(A[r], names, tol) for r in range(k)]


def _families(leg: int, platform_terms: Tuple[Array, Array, Array]) -> List[Tuple[str, Array]]:
    """Physically named candidate directions of one leg's 7 parameters ``(B, T, o)``.

    ``B_i`` and ``T_i`` moved together (unobservable without rotations), ``T_i`` turned about
    the vertical through ``B_i`` (unobservable with heave only), an offset traded against a
    joint moved along the neutral leg (unobservable while the leg keeps its direction).
    """
    B, T, n0 = platform_terms
    out = []
    for a, e in zip('xyz', np.eye(3)):
        out.append((f'B[{leg}], T[{leg}] moved together along {a}',
                    np.concatenate([e, e, [0.0]])))
    turn = np.cross([0.0, 0.0, 1.0], T - B)
    out.append((f'T[{leg}] turned about the vertical through B[{leg}]',
                np.concatenate([np.zeros(3), turn, [0.0]])))
    out.append((f'offset[{leg}] traded against B[{leg}] along the leg',
                np.concatenate([-n0, np.zeros(3), [-1.0]])))
    out.append((f'offset[{leg}] traded against T[{leg}] along the leg',
                np.concatenate([np.zeros(3), -n0, [1.0]])))
    out.append((f'offset[{leg}] alone', np.concatenate([np.zeros(6), [1.0]])))
    return out


def _name_null_space(null: Array, names: Sequence[str],
                     families: Sequence[Tuple[str, Array]]) -> List[str]:
    """Recognised families inside the null space, then the rest in reduced row echelon form."""
    found: List[str] = []
    basis = np.zeros((7, 0))
    for name, f in families:
        f = f / np.linalg.norm(f)
        inside = null @ (null.T @ f)                       # projection onto the null space
        if np.linalg.norm(inside) < 1.0 - 1e-6:
            continue
        trial = np.column_stack([basis, f])
        if np.linalg.matrix_rank(trial, tol=1e-6) > basis.shape[1]:   # adds a new direction
            basis = trial
            found.append(name)
    if basis.shape[1] < null.shape[1]:
        # what the families leave: the null space minus their span
        q = np.linalg.qr(basis)[0] if basis.shape[1] else np.zeros((7, 0))
        rest = null - q @ (q.T @ null)
        u, sv, _ = np.linalg.svd(rest, full_matrices=False)
        # exactly the dimensions the families leave (a null space from noisy data is not
        # exactly spanned by them: a threshold on sv would count the leakage as directions)
        found.extend(_rref_directions(u[:, :null.shape[1] - basis.shape[1]], names))
    return found


def _report(J: Array, r: Array, r0: Array, nfev: int, samples: int, rank_rtol: float,
            theta: Array, neutral_height_m: float) -> CalibrationReport:
    s_all = np.linalg.svd(J, compute_uv=False).astype(np.float64, copy=False)   # (no copy)
    tol = rank_rtol * s_all[0]
    rank = int((s_all > tol).sum())
    B, T, _ = _split(theta)
    legs = []
    cov_diag = np.zeros(42)
    for i in range(6):
        cols = _leg_columns(i)
        # thin SVD: Vt is (7, 7) all the same; a full U would be (6N, 6N) (11 GB at N = 6200)
        _, s, Vt = np.linalg.svd(J[:, cols], full_matrices=False)
        keep = s > tol
        null = Vt[~keep].T
        names = [PARAMETER_NAMES[c] for c in cols]
        d0 = T[i] + np.array([0.0, 0.0, neutral_height_m]) - B[i]
        families = _families(i, (B[i], T[i], d0 / np.linalg.norm(d0)))
        weakest = Vt[-1] * (1.0 if Vt[-1][np.argmax(np.abs(Vt[-1]))] > 0 else -1.0)
        legs.append(LegIdentifiability(
            i, s, int(keep.sum()),
            _name_null_space(null, names, families) if null.size else [],
            _combination(weakest, names, 0.05)))
        # (J^T J)^+ on the identifiable subspace of this leg's block
        V = Vt[keep].T
        cov_diag[cols] = (V ** 2 / s[keep] ** 2).sum(axis=1)
    dof = max(r.size - rank, 1)
    noise = float(math.sqrt(float(r @ r) / dof))
    cond = float(s_all[0] / s_all[-1]) if s_all[-1] > 0.0 else math.inf
    return CalibrationReport(
        samples=samples, residual_rms_m=float(np.sqrt(np.mean(r ** 2))),
        residual_max_m=float(np.abs(r).max()),
        initial_residual_rms_m=float(np.sqrt(np.mean(r0 ** 2))),
        singular_values=s_all, rank=rank, rank_rtol=rank_rtol, condition_number=cond,
        legs=legs, parameter_std_m=noise * np.sqrt(cov_diag), noise_estimate_m=noise,
        iterations=nfev)


# ---------------------------------------------------------------------- calibration

def calibrate(data: CalibrationData, nominal: PlatformParams, *, rank_rtol: float = 1e-9,
              xtol: float = 1e-15, ftol: float = 1e-15, gtol: float = 1e-15,
              max_nfev: int = 200) -> CalibrationResult:
    """Identify ``B_i``, ``T_i`` and the encoder offsets by nonlinear least squares.

    Parameters
    ----------
    data : CalibrationData
        At least 7 samples (42 unknowns, 6 residuals per sample).
    nominal : PlatformParams
        Start (its joints and encoder offsets) and everything not identified (masses,
        strokes, U-joint axes: written explicitly, so they stay the nominal hardware's).
    rank_rtol : float
        Relative tolerance of the rank and of the unobservable directions: a singular value
        below ``rank_rtol * max`` counts as zero. 1e-9 separates exact degeneracies (~1e-16
        relative) from weak but real excitation (the default excitation's smallest is
        ~3e-3 relative).
    xtol, ftol, gtol, max_nfev
        Of :func:`scipy.optimize.least_squares` (method ``'lm'``); tight by default so that
        noise-free data are fitted to rounding.

    Returns
    -------
    CalibrationResult
        A rank-deficient fit is returned too (``report.full_rank`` False, the directions in
        ``report.unobservable``): along those directions the result is the nominal value
        moved by whatever the solver's damping chose, not a measurement.

    Raises
    ------
    InvalidInputError
        Fewer than 7 samples.
    ParameterError
        The calibrated joints are not a valid platform (e.g. a neutral leg outside the
        stroke: the data do not belong to this platform).
    """
    from scipy.optimize import least_squares  # local: scipy.optimize only for calibration

    if data.samples < 7:
        raise InvalidInputError(f'calibrate: need at least 7 samples for 42 parameters, got '
                                f'{data.samples}.')
    start = build_platform(nominal)
    z0 = start.neutral_height_m
    theta0 = parameter_vector(start)
    r0 = residuals_m(theta0, data, z0)
    sol = least_squares(residuals_m, theta0, jac=identification_jacobian, args=(data, z0),
                        method='lm', xtol=xtol, ftol=ftol, gtol=gtol, max_nfev=max_nfev,
                        x_scale=1.0)
    theta = sol.x
    J = identification_jacobian(theta, data, z0)
    report = _report(J, residuals_m(theta, data, z0), r0, int(sol.nfev), data.samples,
                     rank_rtol, theta, z0)
    B, T, offsets = _split(theta)
    params = with_measured_joints(nominal, B, T, offsets)
    return CalibrationResult(params=params, platform=build_platform(params), theta=theta,
                             report=report)


def compare_with_truth(calibrated: Platform, truth: Platform,
                       nominal: Optional[Platform] = None) -> Dict[str, Any]:
    """Estimated minus true joints and offsets (when the truth is known, e.g. simulated).

    Returns
    -------
    dict
        ``base_joint_error_m`` (6, 3), ``top_joint_error_m`` (6, 3), ``offset_error_m`` (6)
        (calibrated - true); ``max_joint_error_m``, ``max_offset_error_m``; with ``nominal``
        also ``true_base_joint_deviation_m`` etc. (true - nominal), the errors there were to
        find, and ``max_true_joint_deviation_m``.
    """
    out: Dict[str, Any] = {
        'base_joint_error_m': calibrated.base_joints_world - truth.base_joints_world,
        'top_joint_error_m': calibrated.top_joints_platform - truth.top_joints_platform,
        'offset_error_m': calibrated.encoder_offsets_m - truth.encoder_offsets_m,
    }
    out['max_joint_error_m'] = float(max(np.abs(out['base_joint_error_m']).max(),
                                         np.abs(out['top_joint_error_m']).max()))
    out['max_offset_error_m'] = float(np.abs(out['offset_error_m']).max())
    if nominal is not None:
        out['true_base_joint_deviation_m'] = truth.base_joints_world - nominal.base_joints_world
        out['true_top_joint_deviation_m'] = (truth.top_joints_platform
                                             - nominal.top_joints_platform)
        out['true_offset_m'] = truth.encoder_offsets_m - nominal.encoder_offsets_m
        out['max_true_joint_deviation_m'] = float(max(
            np.abs(out['true_base_joint_deviation_m']).max(),
            np.abs(out['true_top_joint_deviation_m']).max()))
    return out


# ------------------------------------------------------------------------ excitation

def excitation_sines(amplitude_scale: float = 1.0
                     ) -> List[Tuple[int, float, float, float, float]]:
    """Return the excitation as sine components.

    Each ``(dof, amplitude, frequency_hz, phase_rad, offset)``.

    Amplitudes and the heave offset are multiplied by ``amplitude_scale``; frequencies are
    whole cycles per :data:`EXCITATION_PERIOD_S`. ``stewart_sim.trajectory.profiles`` streams them
    as the ``calibration`` profile.
    """
    if not (math.isfinite(amplitude_scale) and amplitude_scale > 0.0):
        raise ParameterError(f'amplitude_scale: must be > 0, got {amplitude_scale!r}.')
    return [(dof, amplitude_scale * a, cycles / EXCITATION_PERIOD_S, phase, amplitude_scale * o)
            for dof, a, cycles, phase, o in EXCITATION_SINES]


def excitation_trajectory(t_s: ArrayLike, amplitude_scale: float = 1.0
                          ) -> Tuple[Array, Array, Array]:
    """Pose, pose rates and pose accelerations of the excitation at times ``t_s`` (no ramps).

    Returns
    -------
    pose, pose_rates, pose_accels : ndarray, ``t_s.shape + (6,)``
        [m, rad], [m/s, rad/s], [m/s^2, rad/s^2] (Euler-angle derivatives), closed form.
    """
    t = np.asarray(t_s, dtype=float)[..., None]
    pose = np.zeros(t.shape[:-1] + (6,))
    rate, acc = np.zeros_like(pose), np.zeros_like(pose)
    for dof, a, f, ph, o in excitation_sines(amplitude_scale):
        w = 2.0 * math.pi * f
        arg = w * t[..., 0] + ph
        pose[..., dof] += o + a * np.sin(arg)
        rate[..., dof] += a * w * np.cos(arg)
        acc[..., dof] -= a * w * w * np.sin(arg)
    return pose, rate, acc


def excitation_poses(platform: Platform, n_poses: int = 60, margin_m: float = 0.01,
                     design: str = 'optimal', seed: int = 0, amplitude_scale: float = 1.0,
                     candidates: int = 20000) -> Array:
    """Poses for a calibration, every one inside the strokes with ``margin_m`` to spare.

    Parameters
    ----------
    platform : Platform
        The nominal platform (its Jacobian chooses the poses; its strokes bound them).
    n_poses : int
        Number of poses (>= 7).
    margin_m : float
        Clearance of every leg from both stroke ends [m]
        (:func:`stewart_model.kinematics.check_workspace`).
    design : {'optimal', 'trajectory'}
        ``optimal``: static poses (a tracker measuring at rest) chosen greedily for a
        D-optimal design: ``candidates`` poses drawn uniformly in a box of +-0.6 stroke
        (x, y), +-0.5 stroke (z, about the heave of mid-stroke), +-0.4 rad (roll, pitch),
        +-0.6 rad (yaw), those inside the strokes kept, then one at a time the pose that
        adds most to ``sum_legs log det(J_leg^T J_leg)`` (rank-one updates; the six legs'
        7-parameter blocks are independent). ``trajectory``: ``n_poses`` samples over one
        period of :func:`excitation_trajectory`, amplitudes shrunk by 5 % steps until they fit.
    seed : int
        Seed of the candidate draw (``optimal``).
    amplitude_scale : float
        Scale of the trajectory (``trajectory``).
    candidates : int
        Candidate draws (``optimal``).

    Returns
    -------
    ndarray (n_poses, 6)

    Raises
    ------
    UnreachablePoseError
        Too few candidates inside the strokes, or not even a 5 %-scaled trajectory fits.

    Notes
    -----
    Greedy D-optimal selection: with ``A_l`` the information of leg ``l`` so far, a
    candidate's rows ``r_l`` add ``log(1 + r_l^T A_l^-1 r_l)`` to ``log det A_l``. With 60
    poses on the default platform the smallest singular value is ~0.16 (the trajectory
    sampled at 60 poses: ~0.06), a factor 2.5 less noise in the weakest direction.
    """
    n = int(n_poses)
    if n < 7:
        raise InvalidInputError(f'n_poses: need at least 7 (42 parameters), got {n_poses!r}.')
    if design not in EXCITATION_DESIGNS:
        raise InvalidInputError(f'design: {design!r} is not one of '
                                f'{", ".join(EXCITATION_DESIGNS)}.')
    if design == 'trajectory':
        return _trajectory_poses(platform, n, amplitude_scale, margin_m)
    cand = _candidate_poses(platform, n, seed, candidates, margin_m)
    return cand[_d_optimal_choice(platform, cand, n)]


def _trajectory_poses(platform: Platform, n: int, amplitude_scale: float,
                      margin_m: float) -> Array:
    """``n`` poses of the excitation trajectory, scaled down by 5 % until inside the stroke."""
    t = np.arange(n) * (EXCITATION_PERIOD_S / n)
    scale = float(amplitude_scale)
    for _ in range(60):
        poses = excitation_trajectory(t, scale)[0]
        if check_workspace(platform, poses, margin_m).all_in_workspace:
            return poses
        scale *= 0.95
    raise UnreachablePoseError(f'excitation_poses: no scaled excitation keeps {margin_m:g} m '
                               'from the stroke ends on this platform.')


def _candidate_poses(platform: Platform, n: int, seed: int, candidates: int,
                     margin_m: float) -> Array:
    """Random poses about mid-stroke, those inside the stroke by ``margin_m`` (>= 2 n of them)."""
    rng = np.random.default_rng(int(seed))
    stroke = platform.stroke_m
    mid = 0.5 * (platform.min_length_m + platform.max_length_m)
    # heave of mid-stroke: lengths grow ~ n_z per unit heave at the neutral pose
    n_z = float(np.mean((platform.top_joints_platform[:, 2] + platform.neutral_height_m
                         - platform.base_joints_world[:, 2]) / platform.neutral_lengths_m))
    z_mid = (mid - float(np.mean(platform.neutral_lengths_m))) / n_z
    half = np.array([0.6 * stroke, 0.6 * stroke, 0.5 * stroke, 0.4, 0.4, 0.6])
    cand = rng.uniform(-1.0, 1.0, (int(candidates), 6)) * half
    cand[:, 2] += z_mid
    cand = cand[check_workspace(platform, cand, margin_m).in_workspace]
    if cand.shape[0] < 2 * n:
        raise UnreachablePoseError(f'excitation_poses: only {cand.shape[0]} of {candidates} '
                                   f'candidate poses keep {margin_m:g} m from the stroke ends; '
                                   f'need at least {2 * n} (raise candidates or lower margin_m).')
    return cand


def _d_optimal_choice(platform: Platform, cand: Array, n: int) -> List[int]:
    """Choose ``n`` candidates greedily for the largest ``sum_l log det A_l``; their indices."""
    theta = parameter_vector(platform)
    J = identification_jacobian(theta, CalibrationData(np.zeros(cand.shape), cand),
                                platform.neutral_height_m).reshape(cand.shape[0], 6, 42)
    rows = np.stack([J[:, i][:, _leg_columns(i)] for i in range(6)], axis=1)   # (C, 6, 7)
    # A tiny prior makes the first rank-one updates well defined (it does not steer).
    info = np.broadcast_to(1e-9 * np.eye(7), (6, 7, 7)).copy()
    chosen: List[int] = []
    for _ in range(n):
        gain = np.log1p(np.einsum('cli,lij,clj->cl', rows, np.linalg.inv(info), rows))
        score = gain.sum(axis=1)
        score[chosen] = -np.inf
        k = int(np.argmax(score))
        chosen.append(k)
        info = info + np.einsum('li,lj->lij', rows[k], rows[k])
    return chosen
