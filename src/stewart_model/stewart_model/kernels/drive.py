"""The simulator drive's step: command check, hand-back slew, soft limits, plant step, encoders.

One compiled call per simulated step (``stewart_sim.plant.core.PlantCore`` owns the drive's
constants and state, ``DRIVE_*`` / ``DS_*`` of :mod:`.layout`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .algebra import _clip, _maximum, _minimum
from .layout import (DRIVE_A2, DRIVE_DT, DRIVE_KP, DRIVE_KV, DRIVE_MAX_COMMAND, DRIVE_QUANTUM,
                     DRIVE_REJECTED, DRIVE_S_MAX, DRIVE_S_MIN, DRIVE_SLEW_STEP, DS_APPLIED,
                     DS_COUNTS, DS_ENGAGED, DS_FLAGS, DS_OFFSETS, DS_WORK, OUT_ROWS, PLANT_OK,
                     W_LDOT, W_LEN)
from .legs import _soft_limit_leg
from .options import _JIT, njit
from .plant import _advance_outputs, _encoder_readings, _same_state, _state_terms

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

@njit(**_JIT)
def _drive_step(x: Array, command: Array, h: float, substeps: int, L: Array, c: Array,
                ws: Array, d: Array, ds: Array, out: Array, check: bool, transfer: bool,
                soft: bool) -> int:
    """Take one step of the plant through its drive, in one call.

    The drive (``stewart_sim.plant.core.PlantCore.step``): ``check`` the command (6,) [A]
    (finite, within ``d[DRIVE_MAX_COMMAND]``; else :data:`DRIVE_REJECTED` and nothing
    changes); with ``transfer`` and the hand-back flag set, move it from the last applied
    currents by at most ``d[DRIVE_SLEW_STEP]`` (the flag clears once nothing is moved);
    with ``soft``, the soft stroke limits of :func:`plant_dynamics.soft_limit_leg` at the
    lengths and rates of the current state (a leg inside its envelope passes unchanged). Then
    :func:`plant_advance_outputs` with those currents (``x`` (12,) in place, ``substeps`` RK4
    steps of ``h`` [s]), the outputs into ``out[:10]`` and the encoders and
    load cells of :func:`encoder_readings` into ``out[10:13]``. ``ds``
    (:data:`DRIVE_ROWS`, 6) holds the applied currents, offsets, counts, the soft limits'
    legs and the flags (rows ``DS_*``). Returns :data:`PLANT_OK` or a status.
    """
    cur = ds[DS_WORK]
    lim = d[DRIVE_MAX_COMMAND]
    for i in range(6):
        v = command[i]
        if check and not (math.isfinite(v) and abs(v) <= lim):
            return DRIVE_REJECTED
        cur[i] = v
    applied = ds[DS_APPLIED]
    if transfer and ds[DS_FLAGS, 0] != 0.0:   # bounded hand-back after the safe state
        du = d[DRIVE_SLEW_STEP]
        same = True
        for i in range(6):
            s = _clip(cur[i], applied[i] - du, applied[i] + du)
            same = same and s == cur[i]
            cur[i] = s
        if same:
            ds[DS_FLAGS, 0] = 0.0
    engaged = 0
    if soft:                                  # at the lengths and rates of this state
        if not _same_state(x, ws):
            _state_terms(x, L, c, ws)
        for i in range(6):
            o = _soft_limit_leg(cur[i], ws[W_LEN, i], ws[W_LDOT, i], d[DRIVE_S_MIN],
                                d[DRIVE_S_MAX], d[DRIVE_A2], d[DRIVE_KV], d[DRIVE_KP],
                                math.sqrt, _minimum, _maximum)
            ds[DS_ENGAGED, i] = 0.0
            if o != cur[i]:
                ds[DS_ENGAGED, i] = 1.0
                engaged += 1
                cur[i] = o
    ds[DS_FLAGS, 1] = engaged
    status = _advance_outputs(x, cur, h, substeps, L, c, ws, out)
    if status != PLANT_OK:
        return status
    for i in range(6):
        applied[i] = cur[i]
    _encoder_readings(out, ds[DS_OFFSETS], d[DRIVE_QUANTUM], d[DRIVE_DT], ds[DS_COUNTS],
                      False, out[len(OUT_ROWS):])
    return PLANT_OK


#: One step of the plant through its drive (:func:`_drive_step`; called directly, one Python
#: call per step).
plant_drive_step = _drive_step
