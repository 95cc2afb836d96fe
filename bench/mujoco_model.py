"""The stewart platform as a MuJoCo model, for side-by-side benchmarks only.

MuJoCo is a benchmark-only extra (``bench/requirements-bench.txt``); nothing in the suite
imports this module, and it imports ``mujoco`` only when a model is built.

How the mechanism maps (all numbers from a :class:`stewart_model.Platform`, default
``stewart_model.default_platform()``)
----------------------------------------------------------------------------------------
* **World**: fixed base, gravity ``-g e_z`` (``platform.gravity_m_s2``). No geoms, no
  contacts: the only constraints are the loop closures below.
* **Platform**: a free body whose frame origin is the top-plate centroid ``p`` (so its
  ``xpos`` is ``p_world``), axes parallel to the world at the neutral pose; mass
  ``platform.mass_kg``, CoM ``platform.com_platform``, full inertia tensor about the CoM
  ``platform.inertia_com_platform`` (the model's composite top assembly, docs/MODEL.md).
* **Each leg** = two bodies, as in the exact model (docs/MODEL.md, "Derivation summary of
  exact"): a *lower body* (mass ``lower_leg.mass_kg``, CoM ``com_from_base_joint_m`` from
  ``B_i`` along ``n``, inertia ``inertia_transverse_kg_m2`` about transverse axes and
  ``inertia_axial_kg_m2`` about ``n``) and an *upper body* (``upper_leg``, CoM
  ``com_from_top_joint_m`` below ``T_i``) joined by a **slide joint along the leg axis**
  (the nut on the screw: no relative rotation, as the exact model's nut anti-rotation).
  The slide coordinate is ``l_a - l_a0``; its ``armature`` is the ball screw's reflected
  rotor + screw inertia ``(2 pi / p^b)^2 (I^m + I^screw)`` (375 kg by default).
* **Actuation**: one ``motor`` per slide joint with ``ctrl`` = motor current [A] and
  ``gear = K_t 2 pi / p^b``: the generalised force on the slide is the screw's axial force
  of a frictionless screw, ``F = (2 pi / p^b) K_t i``, exactly the plant's
  ``F = k_sigma (K_t i - m_r l'')`` at ``mu^b = 0`` (the ``m_r l''`` part is the armature).
  So both simulators take the same current history.

Two ways to close the six loops (``variant``):

``'ujoint'`` (default; the honest mechanism). The tree is rooted at the platform: per leg,
the upper body hangs from the platform at ``T_i`` on **two hinges in one body** (MuJoCo
composes the joints of a body in order, so the first hinge's axis ``u1`` is fixed in the
platform and the second, ``y_leg = unit(n x u1)``, is fixed in the leg: a universal joint
without an intermediate cross body); the lower body hangs from the upper one on the slide
joint; the spherical joint at ``B_i`` is a ``connect`` equality (3 rows: the point ``B_i``
of the lower body stays on the world point ``B_i``, rotation free). 6 + 6 x 3 = 24 dofs,
18 equality rows, 6 DOF left. Leg spin about ``n`` is imposed by the U-joint, exactly as
in the exact model (``LegKinematics.leg_spin_rates_rad_s``).

``'spherical'`` (the usual MJCF idiom). Each leg is its own tree from the world: ball joint
at ``B_i``, slide joint, and the U-joint replaced by a ``connect`` at ``T_i`` (a spherical
joint). 6 + 6 x 4 = 30 dofs, 18 rows, 12 DOF: the six leg spins are free. With the
default parameters the legs have no axial inertia, so the exact model's spin carries no
kinetic energy and, without friction, the two variants have the same platform motion; but
a free spin with zero inertia makes MuJoCo's mass matrix singular, so this variant gives
each body ``SPIN_INERTIA_KG_M2`` about ``n`` (a torque-free axisymmetric leg keeps its spin
at zero, so this changes nothing else).

Approximations and differences (why the comparison is made without friction):

* The equality constraints are **soft** (MuJoCo's ``solref``/``solimp``): a constraint row's
  acceleration is ``d a_ref + (1 - d) a_free``, ``a_ref = -b v - k r`` pulling the violation
  ``r`` back. We use ``solimp`` d = 0.9999 (MuJoCo's maximum) and ``solref`` time constant
  ``SOLREF_TIMECONST_S`` = 2 ms (the smallest MuJoCo accepts at a 1 ms step), critically
  damped; the violation is reported (:meth:`MujocoStewart.constraint_violation_m`).
* Friction: the plant's joint friction is load dependent (``c |reaction| dir(w_rel)``) and
  the screw's is a power-flow-dependent efficiency; MuJoCo's ``frictionloss`` is a constant
  Coulomb bound per dof (a constraint row). With ``friction=True`` the model gets
  ``frictionloss`` sized from the mean static axial load ``F_static``: slide, the screw's
  loss ``F_static (tan(lambda + phi) / tan(lambda) - 1)`` (80 N by default); each joint
  that is a dof, ``c |F_static|`` (``'ujoint'``: the two U-joint hinges, ``c^Ul``, 3.2 N m;
  the spherical joint is a ``connect`` there and has none; ``'spherical'``: the ball joint,
  ``c^Sl``). The same size, not the same law; for timing only (friction rows make
  MuJoCo's solve non-smooth). The accuracy comparison runs both simulators without
  friction.
* The rotor's coupling to the leg spin (paper eq 36) is neglected in both. End stops are
  not modelled (the benchmark stays inside the stroke).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from stewart_model import Platform, default_platform, inverse_kinematics, inverse_dynamics
from stewart_model.actuator import reflected_inertia_kg
from stewart_model.rotations import rotation_matrix, rpy_from_matrix

#: Time constant of the equality constraints' reference dynamics [s] (MuJoCo ``solref``).
SOLREF_TIMECONST_S = 2e-3
#: Damping ratio of that reference dynamics.
SOLREF_DAMPRATIO = 1.0
#: Impedance of the equality constraints (MuJoCo's maximum is 0.9999).
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Axial inertia given to each leg body in the ``'spherical'`` variant [kg m^2].
SPIN_INERTIA_KG_M2 = 1e-4

#: Axial inertia floor in the ``'ujoint'`` variant [kg m^2]: MuJoCo rejects a moving body
#: with a zero principal inertia; the spin is imposed there, so this adds
#: ``0.5 * 1e-9 * w_s^2`` to the kinetic energy and nothing else.
MIN_AXIAL_INERTIA_KG_M2 = 1e-9

VARIANTS = ('ujoint', 'spherical')
INTEGRATORS = ('RK4', 'Euler', 'implicitfast', 'implicit')


def _f(x: float) -> str:
    return repr(float(x))


def _v(xs: Sequence[float]) -> str:
    return ' '.join(_f(x) for x in xs)


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix (Shepperd)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        q = ((R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s)
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2.0
        q = ((R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s)
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        q = ((R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s)
    q = np.array(q)
    return q / np.linalg.norm(q) * (1.0 if q[0] >= 0.0 else -1.0)


def static_forces_n(platform: Platform, pose: Optional[np.ndarray] = None) -> np.ndarray:
    """Axial screw forces that hold ``pose`` at rest, exact model, friction as in ``platform``."""
    p = np.zeros(6) if pose is None else np.asarray(pose, float)
    return inverse_dynamics(platform, p, np.zeros(6), np.zeros(6), 'exact').axial_force_n


def force_per_amp_n(platform: Platform) -> float:
    """Axial force per motor current of a frictionless screw, ``K_t 2 pi / p^b`` [N/A]."""
    act = platform.actuator
    return float(act.torque_constant_nm_per_a) * 2.0 * math.pi / float(act.screw_lead_m)


def build_mjcf(platform: Optional[Platform] = None, *, variant: str = 'ujoint',
               dt_s: float = 1e-3, integrator: str = 'RK4', friction: bool = False,
               solref_timeconst_s: float = SOLREF_TIMECONST_S,
               solref_dampratio: float = SOLREF_DAMPRATIO,
               solimp: Sequence[float] = SOLIMP) -> str:
    """MJCF text of the mechanism (see the module docstring).

    Parameters
    ----------
    platform : Platform, optional
        Default ``stewart_model.default_platform()``.
    variant : {'ujoint', 'spherical'}
        How the loops are closed (module docstring).
    dt_s, integrator
        ``opt.timestep`` and ``opt.integrator`` (``RK4``, ``Euler``, ``implicitfast``,
        ``implicit``).
    friction : bool
        Add constant ``frictionloss`` sized from the static loads (timing only).
    solref_timeconst_s, solref_dampratio, solimp
        Softness of the 18 equality rows.
    """
    if variant not in VARIANTS:
        raise ValueError(f'variant: one of {VARIANTS}, got {variant!r}')
    if integrator not in INTEGRATORS:
        raise ValueError(f'integrator: one of {INTEGRATORS}, got {integrator!r}')
    plat = platform or default_platform()
    kin = inverse_kinematics(plat, np.zeros(6), np.zeros(6), np.zeros(6))
    frames = np.asarray(kin.leg_frames)            # (6, 3, 3): columns x_leg, y_leg, n
    B = np.asarray(plat.base_joints_world)
    Tp = np.asarray(plat.top_joints_platform)
    l0 = np.asarray(kin.lengths_m)
    z0 = float(plat.neutral_height_m)
    lo, up = plat.lower_leg, plat.upper_leg
    armature = reflected_inertia_kg(plat.actuator)
    gear = force_per_amp_n(plat)
    ia_l, ia_u = float(lo.inertia_axial_kg_m2), float(up.inertia_axial_kg_m2)
    floor = SPIN_INERTIA_KG_M2 if variant == 'spherical' else MIN_AXIAL_INERTIA_KG_M2
    ia_l, ia_u = max(ia_l, floor), max(ia_u, floor)
    inertia = np.asarray(plat.inertia_com_platform)
    full_inertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2],
                    inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    com = np.asarray(plat.com_platform)

    fl_slide = fl_s = fl_u = 0.0
    if friction:
        f0 = np.abs(static_forces_n(plat))
        act, jf = plat.actuator, plat.joint_friction
        lam = math.atan(act.screw_lead_m / (2.0 * math.pi * act.screw_radius_m))
        phi = math.atan(act.screw_friction_coefficient)
        fl_slide = float(f0.mean()) * (math.tan(lam + phi) / math.tan(lam) - 1.0)
        fl_s = float(jf.spherical_m) * float(f0.mean())
        fl_u = float(jf.universal_m) * float(f0.mean())

    sr = f'solref="{_f(solref_timeconst_s)} {_f(solref_dampratio)}" solimp="{_v(solimp)}"'
    out = [f'<mujoco model="stewart_{variant}">',
           '  <compiler angle="radian" autolimits="true"/>',
           f'  <option timestep="{_f(dt_s)}" integrator="{integrator}" '
           f'gravity="0 0 {_f(-plat.gravity_m_s2)}" solver="Newton" tolerance="1e-10" '
           'iterations="50">',
           '    <flag contact="disable"/>',
           '  </option>',
           '  <worldbody>']
    platform_body = [
        f'    <body name="platform" pos="0 0 {_f(z0)}">',
        '      <freejoint name="platform"/>',
        f'      <inertial pos="{_v(com)}" mass="{_f(plat.mass_kg)}" '
        f'fullinertia="{_v(full_inertia)}"/>']
    eq = []
    if variant == 'ujoint':
        out += platform_body
        for i in range(6):
            q = _quat_wxyz(frames[i])               # leg frame in the platform (R = I)
            out += [
                f'      <body name="upper{i}" pos="{_v(Tp[i])}" quat="{_v(q)}">',
                f'        <joint name="u1_{i}" type="hinge" axis="1 0 0" '
                f'frictionloss="{_f(fl_u)}"/>',
                f'        <joint name="uy_{i}" type="hinge" axis="0 1 0" '
                f'frictionloss="{_f(fl_u)}"/>',
                f'        <inertial pos="0 0 {_f(-up.com_from_top_joint_m)}" '
                f'mass="{_f(up.mass_kg)}" '
                f'diaginertia="{_v([up.inertia_transverse_kg_m2] * 2 + [ia_u])}"/>',
                f'        <site name="T{i}" pos="0 0 0"/>',
                f'        <body name="lower{i}" pos="0 0 {_f(-l0[i])}">',
                f'          <joint name="slide{i}" type="slide" axis="0 0 -1" '
                f'armature="{_f(armature)}" frictionloss="{_f(fl_slide)}"/>',
                f'          <inertial pos="0 0 {_f(lo.com_from_base_joint_m)}" '
                f'mass="{_f(lo.mass_kg)}" '
                f'diaginertia="{_v([lo.inertia_transverse_kg_m2] * 2 + [ia_l])}"/>',
                f'          <site name="B{i}" pos="0 0 0"/>',
                '        </body>',
                '      </body>']
            eq.append(f'    <connect name="ball{i}" site1="B{i}" site2="B{i}_world" {sr}/>')
        out.append('    </body>')
        for i in range(6):
            out.append(f'    <site name="B{i}_world" pos="{_v(B[i])}"/>')
    else:
        for i in range(6):
            q = _quat_wxyz(frames[i])
            out += [
                f'    <body name="lower{i}" pos="{_v(B[i])}" quat="{_v(q)}">',
                f'      <joint name="ball{i}" type="ball" frictionloss="{_f(fl_s)}"/>',
                f'      <inertial pos="0 0 {_f(lo.com_from_base_joint_m)}" '
                f'mass="{_f(lo.mass_kg)}" '
                f'diaginertia="{_v([lo.inertia_transverse_kg_m2] * 2 + [ia_l])}"/>',
                f'      <site name="B{i}" pos="0 0 0"/>',
                f'      <body name="upper{i}" pos="0 0 {_f(l0[i])}">',
                f'        <joint name="slide{i}" type="slide" axis="0 0 1" '
                f'armature="{_f(armature)}" frictionloss="{_f(fl_slide)}"/>',
                f'        <inertial pos="0 0 {_f(-up.com_from_top_joint_m)}" '
                f'mass="{_f(up.mass_kg)}" '
                f'diaginertia="{_v([up.inertia_transverse_kg_m2] * 2 + [ia_u])}"/>',
                f'        <site name="T{i}" pos="0 0 0"/>',
                '      </body>',
                '    </body>']
            eq.append(f'    <connect name="ujoint{i}" site1="T{i}" site2="T{i}_platform" {sr}/>')
        out += platform_body
        for i in range(6):
            out.append(f'      <site name="T{i}_platform" pos="{_v(Tp[i])}"/>')
        out.append('    </body>')
    out.append('  </worldbody>')
    out += ['  <equality>'] + eq + ['  </equality>', '  <actuator>']
    out += [f'    <motor name="screw{i}" joint="slide{i}" gear="{_f(gear)}"/>' for i in range(6)]
    out += ['  </actuator>', '</mujoco>']
    return '\n'.join(out) + '\n'


@dataclass
class MujocoStewart:
    """A compiled MuJoCo model of the mechanism with our state conventions.

    ``pose()`` and ``twist()`` use the suite's conventions (docs/MODEL.md): heave from
    ``z_p0``, ``R = Rz Ry Rx``, world-frame twist of ``p``. ``step(currents)`` sets the six
    motor currents [A] (held over the step) and calls ``mj_step``.
    """

    platform: Platform
    variant: str
    model: object
    data: object

    @classmethod
    def build(cls, platform: Optional[Platform] = None, **kwargs) -> 'MujocoStewart':
        """Compile :func:`build_mjcf` (same keyword arguments)."""
        import mujoco
        plat = platform or default_platform()
        model = mujoco.MjModel.from_xml_string(build_mjcf(plat, **kwargs))
        data = mujoco.MjData(model)
        self = cls(plat, kwargs.get('variant', 'ujoint'), model, data)
        self._mj = mujoco
        self._pid = model.body('platform').id
        self._site_pairs = [(model.site(f'{a}{i}').id, model.site(f'{a}{i}{b}').id)
                            for i in range(6)
                            for a, b in ((('B', '_world'),) if self.variant == 'ujoint'
                                         else (('T', '_platform'),))]
        self._slide_qadr = [model.jnt_qposadr[model.joint(f'slide{i}').id] for i in range(6)]
        self._l0 = np.asarray(inverse_kinematics(plat, np.zeros(6)).lengths_m)
        mujoco.mj_forward(model, data)
        return self

    # -- state
    def reset(self, pose: Optional[np.ndarray] = None) -> None:
        """Set the mechanism at rest at ``pose`` (default neutral), legs placed exactly."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        pose = np.zeros(6) if pose is None else np.asarray(pose, float)
        R = rotation_matrix(pose[3:])
        kin = inverse_kinematics(self.platform, pose, np.zeros(6), np.zeros(6))
        kin0 = inverse_kinematics(self.platform, np.zeros(6), np.zeros(6), np.zeros(6))
        frames, frames0 = np.asarray(kin.leg_frames), np.asarray(kin0.leg_frames)
        dl = np.asarray(kin.lengths_m) - np.asarray(kin0.lengths_m)
        fq = m.jnt_qposadr[m.joint('platform').id]
        d.qpos[fq:fq + 3] = [pose[0], pose[1], self.platform.neutral_height_m + pose[2]]
        d.qpos[fq + 3:fq + 7] = _quat_wxyz(R)
        for i in range(6):
            d.qpos[self._slide_qadr[i]] = dl[i]
            if self.variant == 'ujoint':
                # upper-body orientation relative to its neutral frame = Rx(a) Ry(b)
                Q = frames0[i].T @ R.T @ frames[i]
                a = math.atan2(-Q[1, 2], Q[2, 2])
                b = math.asin(max(-1.0, min(1.0, Q[0, 2])))
                d.qpos[m.jnt_qposadr[m.joint(f'u1_{i}').id]] = a
                d.qpos[m.jnt_qposadr[m.joint(f'uy_{i}').id]] = b
            else:
                qa = m.jnt_qposadr[m.joint(f'ball{i}').id]
                d.qpos[qa:qa + 4] = _quat_wxyz(frames0[i].T @ frames[i])
        mj.mj_forward(m, d)

    def step(self, currents_a: np.ndarray) -> None:
        """One ``mj_step`` with the six motor currents [A] held."""
        self.data.ctrl[:] = currents_a
        self._mj.mj_step(self.model, self.data)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def rotation(self) -> np.ndarray:
        """Platform -> world rotation matrix."""
        return np.array(self.data.xmat[self._pid]).reshape(3, 3)

    def pose(self) -> np.ndarray:
        """Platform pose ``(x, y, z - z_p0, roll, pitch, yaw)`` [m, rad]."""
        p = np.array(self.data.xpos[self._pid])
        p[2] -= self.platform.neutral_height_m
        return np.concatenate([p, rpy_from_matrix(self.rotation())])

    def twist(self) -> np.ndarray:
        """World twist ``(v_p, omega)`` of ``p`` (MuJoCo's free joint: omega in the body)."""
        m = self.model
        da = m.jnt_dofadr[m.joint('platform').id]
        v = np.array(self.data.qvel[da:da + 3])
        w_local = np.array(self.data.qvel[da + 3:da + 6])
        return np.concatenate([v, self.rotation() @ w_local])

    def lengths_m(self) -> np.ndarray:
        """Actuated lengths ``l_a = l_a0 + slide``."""
        return self._l0 + self.data.qpos[self._slide_qadr]

    def constraint_violation_m(self) -> float:
        """Largest distance between the two points of a ``connect`` constraint [m]."""
        x = self.data.site_xpos
        return float(max(np.linalg.norm(x[a] - x[b]) for a, b in self._site_pairs))


def rotation_error_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of the relative rotation ``R_a^T R_b`` [rad] (robust for small angles)."""
    E = np.asarray(R_a).T @ np.asarray(R_b)
    s = 0.5 * np.linalg.norm([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    c = 0.5 * (np.trace(E) - 1.0)
    return float(math.atan2(s, c))
