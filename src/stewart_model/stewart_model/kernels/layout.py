"""Sizes, slot indices, row names and status codes of the kernels' arrays (imports no kernel).

The bottom module of :mod:`stewart_model.kernels`: every other module reads its layouts from
here, and it imports nothing of the package, so no module imports in a circle. The packed
platform, the plant's outputs and its workspace are records (:data:`PLATFORM`,
:data:`PLANT_OUTPUT`, :data:`WORKSPACE`); the offsets of the other work arrays are named:
``L_*`` (leg table columns), ``FF_*`` (feedforward scratch rows: a record view of it cost the
feedforward 11 %, see :mod:`.records`).
"""

from __future__ import annotations


import numpy as np
from numpy.typing import NDArray

from ..codes import FK_NOT_CONVERGED, FK_OK, FK_SINGULAR
from ..plant_terms import OUTPUT_ROWS

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# ------------------------------------------------------ leg table and packed platform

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

#: The packed platform (:func:`~stewart_model.kernels.pack_platform`): one float64 field per
#: constant, read under these names by the plant step, the feedforward, the exact inverse
#: dynamics and the controller step (one home per physical constant). Compiled code views the
#: float vector as this record (:func:`~stewart_model.kernels.platform_record`).
PLATFORM_FIELDS = (
    # geometry and masses (kinematics._KinConstants, dynamics.common.DynConstants)
    'neutral_height_m', 'gravity_m_s2', 'lower_com_m', 'upper_com_m', 'lower_length_m',
    'upper_length_m', 'joint_friction', 'inv_reg', 'mass_kg', 'com_x_m', 'com_y_m', 'com_z_m',
    'inertia_xx_kg_m2', 'inertia_xy_kg_m2', 'inertia_xz_kg_m2', 'inertia_yx_kg_m2',
    'inertia_yy_kg_m2', 'inertia_yz_kg_m2', 'inertia_zx_kg_m2', 'inertia_zy_kg_m2',
    'inertia_zz_kg_m2',
    # actuator (plant_terms.ActuatorConstants, params.ActuatorParams)
    'torque_constant_nm_per_a', 'rotor_torque_per_accel_n_s2', 'regularisation_velocity_m_s',
    'lead_angle_rad', 'screw_radius_m', 'screw_lead_m', 'rotor_inertia_kg_m2',
    'screw_inertia_kg_m2', 'screw_friction', 'current_limit_a', 'min_length_m', 'max_length_m',
    # the plant's settings (plant_terms.PlantConfig; defaults where only the model reads them)
    'end_stop_stiffness_n_per_m', 'end_stop_damping_n_s_per_m', 'friction_passes',
    'limit_current')
#: ``joint_friction``, ``screw_friction`` and ``limit_current`` are 0/1, ``friction_passes`` a
#: count, ``inv_reg`` ``dynamics.common.DynConstants.inv_reg``, ``rotor_torque_per_accel_n_s2``
#: the rotor and screw's torque per unit leg acceleration (``ActuatorConstants.m_r``).
PLATFORM = np.dtype([(name, np.float64) for name in PLATFORM_FIELDS])


# ------------------------------------------------------------ plant: workspace layout
#
# One record holds every intermediate of a plant step, each block under its name with its
# shape (compiled code reads ``w.jt[i, k]``: a load at a fixed offset from the record, as the
# row arithmetic it replaces). The workspace crosses the Python boundary as a plain
# (WORKSPACE_ROWS, WORKSPACE_COLUMNS) float array (numba dispatches a float array in a
# fraction of a record array's time); :func:`~stewart_model.kernels.workspace_record` views it
# as this record once per entry point. ``key``/``valid`` remember the state the
# state-dependent blocks belong to, so the outputs at the end of a step and the first RK4
# stage of the next share them (bit for bit: the same computation).

_WS_FIELDS = (
    # state terms (``_state_terms``): valid while ``key`` is the state and ``valid`` 1
    # partial velocities: rows the unit twists, columns [v_lower, v_upper, w_leg] (6 c + leg)
    ('y', (6, 54)),
    ('y_spin', (6, 6)),      # partial velocities of the leg spin
    ('jt', (6, 6)),          # J_l^T: l' per unit twist (rows) and leg (columns)
    ('mass', (6, 6)),        # generalised mass matrix M, legs + top assembly
    ('pose', (6, 21)),       # kinematics groups per leg
    ('vel', (6, 14)),
    ('acc0', (6, 9)),        # body accelerations at zero platform acceleration
    ('dirs', (6, 6)),        # regularised friction directions
    ('bias', (6,)),          # h: the velocity and gravity terms
    ('rest_loads', (54,)),   # G: body loads at zero platform acceleration, per column
    ('length_m', (6,)), ('rate_m_s', (6,)),
    ('rest_accel_m_s2', (6,)),   # l''_0: leg accelerations at zero platform acceleration
    ('spin', (6,)),          # tanh(l' / v_reg): the screws' regularised spin direction
    ('end_stop_n', (6,)),
    ('key', (12,)), ('valid', ()),
    # forward dynamics (``_forward``) and exact inverse dynamics (``_exact_into``)
    ('lu', (6, 6)),          # factors of the forward-dynamics matrix (or of J_l^T)
    ('pivots', (6,)), ('rhs', (6,)), ('accel', (6,)),
    ('k_sigma', (6,)), ('sign', (6,)), ('k_sigma_plus', (6,)), ('k_sigma_minus', (6,)),
    ('joint_torques', (6, 6)),   # joint friction torques per leg (tau_S, tau_U)
    ('loads', (6, 9)),       # body loads (exact inverse dynamics)
    ('body_accels', (54,)),  # body accelerations per partial-velocity column
    ('joint_sums', (18,)),   # tau_S + tau_U per axis and leg
    ('q_fric', (6,)), ('torque_nm', (6,)), ('drive', (6,)), ('t_net', (6,)),
    ('screw_force_n', (6,)), ('work', (6,)),
    # RK4 (``_rk4_into``) and the limited currents
    ('k1', (12,)), ('k2', (12,)), ('k3', (12,)), ('k4', (12,)), ('x_stage', (12,)),
    ('x_new', (12,)), ('currents_a', (6,)),
)

#: The workspace's boundary shape: (WORKSPACE_ROWS, WORKSPACE_COLUMNS) floats, the record's
#: fields, then the spare floats that fill the last row.
WORKSPACE_COLUMNS = 54
_WS_FLOATS = sum(int(np.prod(shape)) for _, shape in _WS_FIELDS)
WORKSPACE_ROWS = -(-_WS_FLOATS // WORKSPACE_COLUMNS)
#: The plant step's workspace record (fields ``_WS_FIELDS``, all float64).
WORKSPACE = np.dtype([(name, np.float64, shape) for name, shape in _WS_FIELDS]
                     + [('spare', np.float64, (WORKSPACE_ROWS * WORKSPACE_COLUMNS
                                               - _WS_FLOATS,))])
assert WORKSPACE.itemsize == 8 * WORKSPACE_ROWS * WORKSPACE_COLUMNS
# The interpreted copy reads the fields as attributes of a ``numpy.record``, whose own
# attributes win over a field of the same name (a field ``base`` read the record's base array).
assert not {name for name, _ in _WS_FIELDS} & set(dir(np.recarray) + dir(np.record))


#: Status codes of :func:`plant_advance` and :func:`plant_outputs`.
PLANT_OK, PLANT_BAD_CURRENTS, PLANT_SINGULAR, PLANT_NOT_FINITE = 0, 1, 2, 3


#: Rows of the (10, 6) array :func:`plant_outputs` fills (``plant_dynamics.OUTPUT_ROWS``),
#: and the record compiled code views it as (:func:`~stewart_model.kernels.output_record`).
OUT_ROWS = OUTPUT_ROWS
PLANT_OUTPUT = np.dtype([(name, np.float64, (6,)) for name in OUT_ROWS])


# ------------------------------------------------------------------ forward kinematics

_FK_OK, _FK_NOT_CONVERGED, _FK_SINGULAR = FK_OK, FK_NOT_CONVERGED, FK_SINGULAR


#: Rows of the scratch arrays of :func:`_fk_newton_into`: vectors (6,) and matrices (6, 6).
FK_VECTORS, FK_MATRICES = 7, 3


# ------------------------------------------------------------------------- feedforward

#: The compiled model codes of the feedforward's forces: ``model`` arguments index this tuple
#: (``exact`` has its own kernel, ``exact_into``: code ``len(COMPILED_MODELS)`` in batches). The
#: user-facing list is :data:`stewart_model.feedforward.FEEDFORWARD_MODELS`.
COMPILED_MODELS = ('none', 'rigid', 'enhanced', 'enhanced_paper')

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
