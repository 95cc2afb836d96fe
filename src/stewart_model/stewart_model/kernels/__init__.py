"""The model's compiled layer (numba): its public face.

Three things run once per 1 ms step: the plant's RK4 step of the exact model, the
controller's forward kinematics of the measured lengths, and its feedforward (IK + inverse
dynamics + motor current). The modules of this package compile, unchanged, the per-leg
kernels (the ``*_leg`` functions) that :mod:`~stewart_model.kinematics`,
:mod:`~stewart_model.dynamics`, :mod:`~stewart_model.actuator` and
:mod:`~stewart_model.plant_terms` run on floats and on arrays, and call them leg by leg: each
leg's tuples stay in registers, and what later stages need is written into preallocated
arrays. The plant step allocates nothing: its workspace (:func:`plant_workspace`) holds every
intermediate. Batches (many demands, many plants, many FK samples) run the same single-sample
functions in a compiled loop.

One module per concern, each importing only those below it (no import cycle):

========================  ==================================================================
:mod:`.options`           numba's options, the interpreted switch
:mod:`.layout`            records' fields, sizes, row offsets, status codes (no kernel)
:mod:`.algebra`           the 6x6 LU solve (one pivot rule), condition number, clip, min/max
:mod:`.legs`              the compiled per-leg kernels, leg-table rows, tuple <-> row helpers
:mod:`.packing`           a platform's leg table and packed constants (built once)
:mod:`.records`           record views: packed platform, plant outputs, plant workspace
:mod:`.plant`             Kane's mass matrix, state terms, forward dynamics, RK4, outputs
:mod:`.friction`          the joint-friction pass and ``Q_fric`` (plant and exact share it)
:mod:`.fk`                the forward kinematics' Newton iteration
:mod:`.feedforward`       IK + rigid / enhanced inverse dynamics + motor currents
:mod:`.exact`             the exact inverse dynamics (joint-friction fixed point)
:mod:`.batch`             the compiled loops over N plants / samples
:mod:`.loader`            warm-up (compile or load once), the interpreted copy
========================  ==================================================================

What is written here rather than taken from a kernel is glue only: per-leg tuples into the
6x6 / 6x54 matrices of Kane's method, the plant's equation of motion assembled from them, the
RK4 combination, the Newton iteration, the enhanced and exact models' solves, a 6x6 LU solve
and a condition number. No BLAS/LAPACK from compiled code (numba would bind scipy's second
OpenBLAS; see docs/PERFORMANCE.md). The tests hold every output to the numpy paths (written
separately) to rounding, and every function to this same source run by CPython
(:func:`interpreted`, also ``PlantConfig(backend='python')``) bit for bit.

numba caches the machine code next to each file (``__pycache__``); ``tools/bootstrap.sh``
fills the cache after each build (:func:`warm_up`), so nodes only load it. No ``fastmath``:
IEEE arithmetic, runs are bit-identical from run to run. Every sum is accumulated in the
order of the code it replaced (sums over the 54 partial-velocity columns in column order).

Other packages use the names below only (``from stewart_model import kernels``); compiled
code elsewhere (the controller step) calls the compiled functions of this list from its own
``njit`` functions.
"""

from __future__ import annotations

from .algebra import _clip as clip
from .algebra import _condition6_into as condition6_into
from .algebra import _solve6 as solve6
from .algebra import PIVOT_MIN, condition6, frobenius_condition6_into, solve6_into
from .batch import feedforward_batch, fk_batch, plant_advance_batch, plant_outputs_batch
from .feedforward import _feedforward_into as feedforward_into_kernel
from .exact import _exact_into as exact_into
from .feedforward import _ff_currents as ff_currents
from .feedforward import _ff_forces as ff_forces
from .feedforward import _ff_kinematics as ff_kinematics
from .feedforward import feedforward, feedforward_into, ff_scratch
from .fk import _fk_newton_into as fk_newton_into
from .fk import _jacobian_lengths_into as jacobian_lengths_into
from .fk import fk_newton
from .layout import (BATCH_MODELS, COMPILED_MODELS, FF_SCRATCH_COLUMNS, FF_SCRATCH_ROWS,
                     FK_MATRICES, FK_NOT_CONVERGED, FK_OK, FK_SINGULAR, FK_VECTORS,
                     ID_NOT_CONVERGED, ID_OK, ID_SINGULAR, LEG_COLUMN_NAMES, OUT_ROWS,
                     PLANT_OUTPUT, PLATFORM, PLATFORM_FIELDS,
                     PLANT_BAD_CURRENTS, PLANT_NOT_FINITE, PLANT_OK, PLANT_SINGULAR,
                     WORKSPACE, WORKSPACE_COLUMNS, WORKSPACE_ROWS)
from .loader import PARTS, ensure_loaded, interpreted, warm_up
from .packing import leg_table, pack_platform
from .plant import _advance_outputs as plant_advance_outputs_kernel
from .plant import _leg_motion as leg_motion
from .plant import _soft_limit as soft_limit
from .plant import (encoder_readings, evaluate, plant_advance, plant_advance_outputs,
                    plant_outputs, plant_workspace, rk4)
from .records import output_record, platform_record, workspace_record

__all__ = [
    # algebra
    'clip', 'solve6', 'solve6_into', 'frobenius_condition6_into', 'PIVOT_MIN', 'condition6',
    'condition6_into',
    # platform packing
    'leg_table', 'pack_platform', 'platform_record', 'LEG_COLUMN_NAMES', 'PLATFORM',
    'PLATFORM_FIELDS',
    # plant
    'plant_workspace', 'plant_advance', 'plant_outputs', 'plant_advance_outputs', 'evaluate',
    'rk4', 'encoder_readings', 'WORKSPACE_ROWS', 'WORKSPACE_COLUMNS', 'WORKSPACE',
    'workspace_record', 'OUT_ROWS',
    'PLANT_OUTPUT', 'output_record', 'PLANT_OK',
    'PLANT_BAD_CURRENTS', 'PLANT_SINGULAR', 'PLANT_NOT_FINITE',
    # what the simulator's drive step (stewart_sim.plant.drive_kernel) compiles against
    'plant_advance_outputs_kernel', 'leg_motion', 'soft_limit',
    # forward kinematics
    'fk_newton', 'fk_newton_into', 'jacobian_lengths_into', 'fk_batch', 'FK_OK',
    'FK_NOT_CONVERGED', 'FK_SINGULAR', 'FK_VECTORS', 'FK_MATRICES',
    # feedforward
    'feedforward', 'feedforward_into', 'feedforward_into_kernel', 'ff_kinematics',
    'ff_forces', 'ff_currents', 'ff_scratch', 'feedforward_batch', 'COMPILED_MODELS',
    'BATCH_MODELS', 'FF_SCRATCH_ROWS', 'FF_SCRATCH_COLUMNS', 'ID_OK', 'ID_SINGULAR',
    'ID_NOT_CONVERGED',
    # exact inverse dynamics (the controller step's exact feedforward)
    'exact_into',
    # batches of plants
    'plant_advance_batch', 'plant_outputs_batch',
    # loading
    'warm_up', 'ensure_loaded', 'interpreted', 'PARTS',
]
