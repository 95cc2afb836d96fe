"""Sizes, slot indices, row names and status codes of the kernels' arrays (imports no kernel).

The bottom module of :mod:`stewart_model.kernels`: every other module reads its layouts from
here, and it imports nothing of the package, so no module imports in a circle. Indices into
the packed arrays are named: ``C_*`` (plant constants), ``F_*`` (feedforward constants),
``L_*`` (leg table columns), ``W_*`` (workspace rows), ``O_*`` (output rows), ``DRIVE_*`` /
``DS_*`` (the simulator drive's constants and state rows), ``FF_*`` (feedforward scratch).
"""

from __future__ import annotations


import numpy as np
from numpy.typing import NDArray

from ..codes import FK_NOT_CONVERGED, FK_OK, FK_SINGULAR
from ..plant_terms import OUTPUT_ROWS

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# ---------------------------------------------------------------- constants vector

#: Columns of the per-leg table :func:`leg_table` builds: the kinematics' ``(T^p, B,
#: u1^p)``, the dynamics' leg constants (``dynamics.common.LC_*`` order) and the screw friction
#: angle ``phi = atan mu^b`` [rad].
LEG_COLUMN_NAMES = (
    'T_x', 'T_y', 'T_z', 'B_x', 'B_y', 'B_z', 'u1_x', 'u1_y', 'u1_z',
    'm_l', 'm_u', 'it', 'da', 'c_s', 'c_u', 'rod_k', 'rod_c', 'phi')
#: Column indices of :data:`LEG_COLUMN_NAMES`: the geometry (9 columns from ``L_GEOMETRY``),
#: the leg constants (``dynamics.common.LC_SIZE`` columns from ``L_LEG_CONSTANTS``), ``phi``.
L_GEOMETRY, L_LEG_CONSTANTS, L_PHI = 0, 9, 17
L_M_L, L_M_U, L_IT, L_DA, L_C_S, L_C_U = 9, 10, 11, 12, 13, 14

#: Layout of the constants vector :func:`pack_constants` builds.
CONSTANT_NAMES = (
    'neutral_height_m', 'd_l', 'd_u', 'g', 'joint_friction', 'inv_reg',
    'mass', 'com_x', 'com_y', 'com_z',
    'I_xx', 'I_xy', 'I_xz', 'I_yx', 'I_yy', 'I_yz', 'I_zx', 'I_zy', 'I_zz',
    'k_t', 'm_r', 'v_reg', 'lam', 'r_b', 'screw_friction',
    'l_min', 'l_max', 'k_stop', 'c_stop', 'friction_passes',
    'current_limit', 'limit_current')
#: Indices of :data:`CONSTANT_NAMES` (``C_COM``, ``C_INERTIA``: the first of 3 and 9).
(C_ZH, C_D_L, C_D_U, C_G, C_JOINT_FRICTION, C_INV_REG, C_MASS, C_COM) = range(8)
C_INERTIA = 10
(C_K_T, C_M_R, C_V_REG, C_LAM, C_R_B, C_SCREW_FRICTION, C_L_MIN, C_L_MAX, C_K_STOP,
 C_C_STOP, C_PASSES, C_CURRENT_LIMIT, C_LIMIT_CURRENT) = range(19, 32)
assert CONSTANT_NAMES[C_COM] == 'com_x' and CONSTANT_NAMES[C_INERTIA] == 'I_xx'
assert CONSTANT_NAMES[C_K_T] == 'k_t' and CONSTANT_NAMES[C_LIMIT_CURRENT] == 'limit_current'


# ------------------------------------------------------------ plant: workspace layout
#
# One (rows, 54) float64 array holds every intermediate of a plant step: each block starts at
# a row (``W_*``), a matrix of r rows takes r rows (its columns from 0), a vector one row.
# Row slices of a C array are C arrays, so compiled code takes its views for free.
# ``W_KEY``/``W_VALID`` remember the state the state-dependent blocks belong to, so the
# outputs at the end of a step and the first RK4 stage of the next share them (bit for bit:
# the same computation).

WORKSPACE_COLUMNS = 54
_WS_BLOCKS = (
    ('Y', 6),        # partial velocities: rows unit twists; [v_lower, v_upper, w_leg] 6 c + leg
    ('YSP', 6),      # partial velocities of the leg spin (6, 6)
    ('JT', 6),       # J_l^T: l' per unit twist (rows) and leg (columns) (6, 6)
    ('M', 6),        # generalised mass matrix, legs + top assembly (6, 6)
    ('POSE', 6),     # kinematics groups per leg (6, 21)
    ('VEL', 6),      # (6, 14)
    ('ACC0', 6),     # body accelerations at zero platform acceleration (6, 9)
    ('DIRS', 6),     # regularised friction directions (6, 6)
    ('LU', 6),       # factors of the forward-dynamics matrix (6, 6)
    ('TQ', 6),       # joint friction torques (6, 6)
    ('LOADS', 6),    # body loads (exact inverse dynamics) (6, 9)
    ('H', 1), ('G', 1), ('LEN', 1), ('LDOT', 1), ('LDD0', 1), ('SPIN', 1), ('FSTOP', 1),
    ('KEY', 1), ('VALID', 1),
    ('PIV', 1), ('BASE', 1), ('ACCEL', 1), ('KS', 1), ('SGN', 1), ('KSP', 1), ('KSM', 1),
    ('D', 1), ('T', 1), ('QF', 1), ('TORQUE', 1), ('DRIVE', 1), ('TNET', 1), ('FSCREW', 1),
    ('WK', 1),
    ('K1', 1), ('K2', 1), ('K3', 1), ('K4', 1), ('XS', 1), ('XNEW', 1), ('CUR', 1),
)


def _rows():
    out, r = {}, 0
    for name, n in _WS_BLOCKS:
        out[name] = r
        r += n
    return out, r


_ROW, WORKSPACE_ROWS = _rows()
(W_Y, W_YSP, W_JT, W_M, W_POSE, W_VEL, W_ACC0, W_DIRS, W_LU, W_TQ, W_LOADS, W_H, W_G, W_LEN,
 W_LDOT,
 W_LDD0, W_SPIN, W_FSTOP, W_KEY, W_VALID, W_PIV, W_BASE, W_ACCEL, W_KS, W_SGN, W_KSP, W_KSM,
 W_D, W_T, W_QF, W_TORQUE, W_DRIVE, W_TNET, W_FSCREW, W_WK, W_K1, W_K2, W_K3, W_K4, W_XS,
 W_XNEW, W_CUR) = (_ROW[b[0]] for b in _WS_BLOCKS)


#: Status codes of :func:`plant_advance` and :func:`plant_outputs`.
PLANT_OK, PLANT_BAD_CURRENTS, PLANT_SINGULAR, PLANT_NOT_FINITE = 0, 1, 2, 3


#: Rows of the (10, 6) array :func:`plant_outputs` fills (``plant_dynamics.OUTPUT_ROWS``).
OUT_ROWS = OUTPUT_ROWS
(O_ACCEL, O_LENGTHS, O_RATES, O_SCREW, O_STOP, O_CURRENTS, O_SATURATED, O_POSE,
 O_TWIST) = range(9)
assert OUT_ROWS[O_SATURATED] == 'current_saturated' and OUT_ROWS[O_TWIST] == 'twist'


# ----------------------------------------------------------------- plant: drive step

#: Slots of the drive's constants (``stewart_sim.plant.core.PlantCore``): the largest accepted
#: command [A], the hand-back slew per step [A], the soft limits [m], twice the braking
#: deceleration [m/s^2], the velocity [A s/m] and position [A/m] gains, the encoder quantum
#: [m] and the step [s].
(DRIVE_MAX_COMMAND, DRIVE_SLEW_STEP, DRIVE_S_MIN, DRIVE_S_MAX, DRIVE_A2, DRIVE_KV, DRIVE_KP,
 DRIVE_QUANTUM, DRIVE_DT) = range(9)
DRIVE_CONSTANTS = 9
#: Rows of the drive's state (DRIVE_ROWS, 6): the currents applied over the last step [A],
#: the encoders' zero offsets [m] and last counts, the legs the soft limits changed (0/1),
#: the currents being worked on [A], and flags (``[0]``: handing back after the safe state,
#: ``[1]``: the number of legs the soft limits changed).
DS_APPLIED, DS_OFFSETS, DS_COUNTS, DS_ENGAGED, DS_WORK, DS_FLAGS = range(6)
DRIVE_ROWS = 6
#: Rows of the array :func:`plant_drive_step` fills: the outputs (:data:`OUT_ROWS`), then the
#: sensor readings (length [m], velocity [m/s], force [N]).
DRIVE_OUT_ROWS = len(OUT_ROWS) + 3
#: Status of :func:`plant_drive_step` for a command it does not accept (the state unchanged).
DRIVE_REJECTED = 4


# ------------------------------------------------------------------ forward kinematics

_FK_OK, _FK_NOT_CONVERGED, _FK_SINGULAR = FK_OK, FK_NOT_CONVERGED, FK_SINGULAR


#: Rows of the scratch arrays of :func:`_fk_newton_into`: vectors (6,) and matrices (6, 6).
FK_VECTORS, FK_MATRICES = 7, 3


# ------------------------------------------------------------------------- feedforward

#: The compiled model codes: ``model`` arguments index this tuple (``exact`` is computed on
#: the interpreted path, or by the batch kernel with code ``len(COMPILED_MODELS)``). The
#: user-facing list is :data:`stewart_model.feedforward.FEEDFORWARD_MODELS`.
COMPILED_MODELS = ('none', 'rigid', 'enhanced', 'enhanced_paper')

#: Layout of the vector :func:`pack_feedforward_constants` builds.
FEEDFORWARD_CONSTANT_NAMES = (
    'neutral_height_m', 'g', 'l_l', 'l_u', 'joint_friction', 'inv_reg', 'com_x', 'com_y',
    'com_z', 'I_xx', 'I_xy', 'I_xz', 'I_yx', 'I_yy', 'I_yz', 'I_zx', 'I_zy', 'I_zz', 'mass',
    'screw_lead_m', 'screw_radius_m', 'regularisation_velocity_m_s', 'rotor_inertia_kg_m2',
    'screw_inertia_kg_m2', 'torque_constant_nm_per_a', 'lead_angle_rad')
#: Indices of :data:`FEEDFORWARD_CONSTANT_NAMES` (``F_COM``, ``F_INERTIA``: the first of 3, 9).
(F_ZH, F_G, F_L_L, F_L_U, F_JOINT_FRICTION, F_INV_REG, F_COM) = range(7)
F_INERTIA, F_MASS, F_ACTUATOR, F_K_T, F_LAM = 9, 18, 19, 24, 25
assert FEEDFORWARD_CONSTANT_NAMES[F_MASS] == 'mass'
assert FEEDFORWARD_CONSTANT_NAMES[F_K_T] == 'torque_constant_nm_per_a'
assert FEEDFORWARD_CONSTANT_NAMES[F_LAM] == 'lead_angle_rad'


# ------------------------------------------- feedforward in two parts (the controller step)
#
# ``_feedforward`` above is the kinematics, the forces and the condition number in one call
# (the public ``feedforward()``, which returns them all). The controller's compiled step
# (``stewart_control._compiled_step``) needs the parts: the kinematics first (the stroke check
# rejects a demand before any dynamics), the forces only for the demand it uses, the
# condition number only where it decides or is published. ``_feedforward`` is these two, so
# the results are the same (``test_feedforward.py::test_feedforward_parts_equal_feedforward``);
# they write into the caller's arrays. The kinematics groups travel between them as rows of
# the caller's scratch (``ff_scratch``), which also holds the 6x6 solves' work: a caller that
# keeps one (the controller step) allocates nothing per sample.

#: Rows of the feedforward's scratch (:func:`ff_scratch`, ``FF_SCRATCH_COLUMNS`` wide): the
#: six legs' kinematics groups (pose, velocity, acceleration: six rows each), then the work of
#: the model's solve (:func:`_enhanced_solve_into`).
FF_POSE, FF_VEL, FF_ACC, FF_SOLVE, FF_SCRATCH_ROWS = 0, 6, 12, 18, 42
FF_SCRATCH_COLUMNS = 26


# ------------------------------------------------------------ exact inverse dynamics

#: Status codes of the compiled inverse dynamics and the batch feedforward.
ID_OK, ID_SINGULAR, ID_NOT_CONVERGED = 0, 2, 4


# ------------------------------------------------------------------ batch feedforward

#: Models of :func:`feedforward_batch`: :data:`COMPILED_MODELS` and ``exact``.
BATCH_MODELS = COMPILED_MODELS + ('exact',)
_EXACT = len(COMPILED_MODELS)
