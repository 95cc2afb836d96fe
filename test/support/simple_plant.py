"""A small rigid-platform plant for the controller tests (not the suite's plant).

Top assembly as a rigid body, massless legs, frictionless ball screws with their rotor + screw
inertia reflected to the leg axis: with ``a = 2 pi K_t / p^b`` [N/A] and
``m_r = J_rot (2 pi / p^b)^2`` [kg] the axial force is ``F = a i - m_r l''``, and

    (M + m_r J^T J) A = a J^T i - h - m_r J^T b,     l'' = J A + b,

with ``W(A) = M A + h`` the platform wrench (:func:`stewart_model.dynamics.platform_wrench`,
affine in the acceleration). Semi-implicit Euler at the control step.
"""
from __future__ import annotations

import math

import numpy as np

from stewart_model.dynamics import platform_wrench
from stewart_model.kinematics import inverse_kinematics, twist_to_pose_rates


class SimplePlant:
    """Rigid platform driven by six current-controlled ball-screw legs."""

    def __init__(self, platform, pose=None):
        self.platform = platform
        act = platform.actuator
        self.force_per_amp = 2.0 * math.pi * act.torque_constant_nm_per_a / act.screw_lead_m
        self.reflected_kg = ((act.rotor_inertia_kg_m2 + act.screw_inertia_kg_m2)
                             * (2.0 * math.pi / act.screw_lead_m) ** 2)
        self.pose = np.zeros(6) if pose is None else np.asarray(pose, float).copy()
        self.twist = np.zeros(6)
        self.force_n = np.zeros(6)

    def legs(self):
        """(lengths, rates, forces) of the current state."""
        kin = inverse_kinematics(self.platform, self.pose, self.twist)
        return kin.lengths_m, kin.length_rates_m_s, self.force_n

    def step(self, current_a, dt_s):
        """Apply the currents for one step."""
        p = self.platform
        kin = inverse_kinematics(p, self.pose, self.twist)
        n = kin.unit_vectors
        jac = np.concatenate([n, np.cross(kin.top_joints_rel_world, n)], axis=-1)
        # One batched call: W(0) = h and W(e_j) - h = column j of M.
        accels = np.vstack([np.zeros(6), np.eye(6)])
        w = platform_wrench(p, np.tile(self.pose, (7, 1)), np.tile(self.twist, (7, 1)), accels)
        h = w[0]
        mass = (w[1:] - h).T
        b = kin.length_accels_m_s2
        lhs = mass + self.reflected_kg * jac.T @ jac
        rhs = self.force_per_amp * jac.T @ np.asarray(current_a, float) - h \
            - self.reflected_kg * jac.T @ b
        acc = np.linalg.solve(lhs, rhs)
        self.force_n = self.force_per_amp * np.asarray(current_a, float) \
            - self.reflected_kg * (jac @ acc + b)
        self.twist = self.twist + acc * dt_s
        self.pose = self.pose + twist_to_pose_rates(self.pose, self.twist) * dt_s
