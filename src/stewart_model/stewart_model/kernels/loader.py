"""Loading the kernels: compile or load every entry point once, and the interpreted copy."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Callable, Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from .. import plant_terms as _plant
from ..geometry import build_platform
from ..params import default_params
from .algebra import condition6
from .batch import feedforward_batch, fk_batch, plant_advance_batch, plant_outputs_batch
from .feedforward import feedforward, feedforward_into
from .fk import fk_newton
from .layout import BATCH_MODELS, COMPILED_MODELS, OUT_ROWS, WORKSPACE_COLUMNS, WORKSPACE_ROWS
from .options import _INTERPRETED
from .packing import leg_table, pack_platform
from .plant import (encoder_readings, evaluate, plant_advance, plant_advance_outputs,
                    plant_outputs, rk4)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# --------------------------------------------------------------------------- loading

_INTERPRETED_PACKAGE: Optional[ModuleType] = None


def interpreted() -> ModuleType:
    """Return this package loaded again for CPython: the same functions, ``njit`` the identity.

    The reference the tests hold the compiled functions to (IEEE arithmetic in the same
    order and the same libm: bit for bit), and ``PlantConfig(backend='python')``. About
    400x slower than compiled. Loaded once, as ``stewart_model._kernels_interpreted``: the
    package's own files under another name, its modules importing one another within it.
    """
    global _INTERPRETED_PACKAGE
    if _INTERPRETED:                  # the copy's own loader: it is the interpreted package
        return sys.modules[__package__ or '']
    if _INTERPRETED_PACKAGE is None:
        here = Path(__file__).resolve().parent
        name = (__package__ or '').rpartition('.')[0] + '._kernels_interpreted'
        spec = importlib.util.spec_from_file_location(
            name, here / '__init__.py', submodule_search_locations=[str(here)])
        assert spec is not None and spec.loader is not None
        package = importlib.util.module_from_spec(spec)
        package.__dict__['INTERPRETED_COPY'] = True   # read by .options: njit the identity
        sys.modules[name] = package
        spec.loader.exec_module(package)
        _INTERPRETED_PACKAGE = package
    return _INTERPRETED_PACKAGE


def warm_up(platform: _plant.Platform | None = None,
            parts: Sequence[str] | None = None) -> float:
    """Compile (or load from numba's cache) the compiled entry points; returns the seconds.

    ``parts`` (default: all of :data:`PARTS`) names the groups to load. ``tools/bootstrap.sh``
    calls it after a build (compiling all), and :func:`ensure_loaded` when a model, plant or
    controller is built, for the groups it calls, so that loading the machine code (~0.5-1 s
    for the first function of a process, ~20 ms for each other) never happens in the middle
    of a run, where a lockstep partner's watchdog would see the pause.
    """
    import time

    if platform is None:
        platform = build_platform(default_params())
    t0 = time.perf_counter()
    legs, consts = leg_table(platform), pack_platform(platform)
    for part in _checked(parts):
        PARTS[part](legs, consts, platform)
        _LOADED.add(part)
    return time.perf_counter() - t0


def _warm_plant(legs: Array, consts: Array, platform: _plant.Platform) -> None:
    """Call every single-platform plant entry point once.

    (The simulator's drive step, which inlines the plant step, is warmed up by
    ``stewart_sim.plant.drive_kernel.warm_up``.)
    """
    x = np.zeros(12)
    evaluate(x, np.zeros(6), legs, consts)
    rk4(x, np.zeros(6), 1e-3, 1, legs, consts)
    ws = np.zeros((WORKSPACE_ROWS, WORKSPACE_COLUMNS))
    plant_advance(x, np.zeros(6), 1e-3, 1, legs, consts, ws)
    out = np.zeros((len(OUT_ROWS), 6))
    plant_outputs(x, np.zeros(6), legs, consts, ws, out)
    plant_advance_outputs(x, np.zeros(6), 1e-3, 1, legs, consts, ws, out)
    for quantum in (0.0, 1e-7):
        encoder_readings(out, np.zeros(6), quantum, 1e-3, np.zeros(6), False, np.zeros((3, 6)))


def _warm_plant_batch(legs: Array, consts: Array, platform: _plant.Platform) -> None:
    """Call the plant's batch entry points once (many platforms a call)."""
    X = np.zeros((2, 12))
    I2 = np.zeros((2, 6))
    L2 = np.ascontiguousarray(np.stack([legs, legs]))
    C2 = np.stack([consts, consts])
    ws = np.zeros((WORKSPACE_ROWS, WORKSPACE_COLUMNS))
    status = np.zeros(2, dtype=np.int64)
    out2 = np.zeros((2, len(OUT_ROWS), 6))
    for with_outputs in (False, True):
        plant_advance_batch(X, I2, 1e-3, 1, L2, C2, ws, status, out2, with_outputs)
    plant_outputs_batch(X, I2, L2, C2, ws, status, out2)


def _warm_fk(legs: Array, consts: Array, platform: _plant.Platform) -> None:
    """Call the forward kinematics' entry points and the condition number once."""
    neutral_height_m = platform.neutral_height_m
    fk_newton(np.full(6, 1.0), np.zeros(6), legs, neutral_height_m, 1e-12, 30, 0.1, 0.2)
    fk_batch(np.full((1, 6), 1.0), np.zeros((1, 6)), legs, neutral_height_m, 1e-12, 30, 0.1,
             0.2, np.zeros((1, 6)), np.zeros((1, 6, 6)), np.zeros(1, dtype=np.int64),
             np.zeros(1), np.zeros(1, dtype=np.int64), np.zeros(1))
    condition6(np.eye(6))


def _warm_feedforward(legs: Array, consts: Array, platform: _plant.Platform) -> None:
    """Call the feedforward's entry points once per model (single sample and batch)."""
    z2 = np.zeros((2, 6))
    for model in range(len(BATCH_MODELS)):
        for cond in (False, True):
            feedforward_batch(z2, z2, z2, legs, consts, model, cond,
                              np.zeros((6, 2, 6)), np.zeros((2, 6, 6)), np.zeros(2),
                              np.zeros(2, dtype=np.int64))
    for model in range(len(COMPILED_MODELS)):
        feedforward(np.zeros(6), np.zeros(6), np.zeros(6), legs, consts, model)
        feedforward_into(np.zeros(6), np.zeros(6), np.zeros(6), legs, consts, model,
                         np.zeros((6, 6)), np.zeros((6, 6)))


#: The groups of entry points :func:`warm_up` loads, by name: ``plant`` (one platform's step,
#: outputs and encoders: the plant model), ``plant_batch`` (many platforms a call), ``fk``
#: (forward kinematics, single and batch, and the condition number), ``feedforward``
#: (single sample and batch, every model).
PARTS: dict[str, Callable[[Array, Array, _plant.Platform], None]] = {
    'plant': _warm_plant, 'plant_batch': _warm_plant_batch, 'fk': _warm_fk,
    'feedforward': _warm_feedforward,
}
#: Loaded so far in this process (interpreted: nothing is compiled, all count as loaded).
_LOADED: set[str] = set(PARTS) if _INTERPRETED else set()


def _checked(parts: Sequence[str] | None) -> tuple[str, ...]:
    names = tuple(PARTS) if parts is None else tuple(parts)
    unknown = [p for p in names if p not in PARTS]
    if unknown:
        raise ValueError(f"unknown kernel parts {unknown}: expected some of {', '.join(PARTS)}")
    return names


def ensure_loaded(platform: _plant.Platform | None = None,
                  parts: Sequence[str] | None = None) -> None:
    """:func:`warm_up` of the ``parts`` (default: all) not loaded yet in this process.

    On ``platform``'s numbers, or the default platform's: the machine code is the same for
    every platform.
    """
    missing = [p for p in _checked(parts) if p not in _LOADED]
    if missing:
        warm_up(platform, missing)
