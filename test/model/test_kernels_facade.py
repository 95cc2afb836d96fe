"""The kernels' public face and its one 6x6 solver with one pivot rule.

``stewart_model.kernels`` is what other packages compile against: every name of its
``__all__`` exists and is public. Its ``solve6_into`` replaces the controller step's own
elimination (multipliers applied to the right-hand side on the fly, ``== 0.0`` pivot test):
written out here as that reference, the two agree bit for bit on matrices whose pivots are
not tiny, and the pivot rule (``> PIVOT_MIN``) decides the rest.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stewart_model import kernels

#: What the controller's compiled step calls (``stewart_control._compiled_step``).
CONTROLLER_NAMES = ('ff_kinematics', 'ff_forces', 'fk_newton_into', 'condition6_into',
                    'jacobian_lengths_into', 'FK_OK', 'FK_VECTORS', 'FK_MATRICES',
                    'FF_SCRATCH_ROWS', 'FF_SCRATCH_COLUMNS', 'COMPILED_MODELS', 'leg_table',
                    'pack_platform', 'platform_record', 'ensure_loaded', 'condition6',
                    'solve6_into', 'frobenius_condition6_into', 'clip')


def test_facade_names_are_public_and_exist() -> None:
    assert len(set(kernels.__all__)) == len(kernels.__all__)
    for name in kernels.__all__:
        assert not name.startswith('_'), name
        assert hasattr(kernels, name), name
    assert set(CONTROLLER_NAMES) <= set(kernels.__all__)


def test_interpreted_copy_has_the_same_face() -> None:
    py = kernels.interpreted()
    assert py is not kernels and py.interpreted() is py
    assert py.__all__ == kernels.__all__
    # the copy runs plain Python functions, the package numba dispatchers
    assert not hasattr(py.solve6_into, 'py_func')
    assert hasattr(kernels.solve6_into, 'py_func')


def _eliminate_on_the_fly(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """Solve as the controller step did: rows swapped whole, ``b`` carried along."""
    w, x = [list(map(float, r)) for r in A], list(map(float, b))
    for k in range(6):
        p, big = k, abs(w[k][k])
        for i in range(k + 1, 6):
            if abs(w[i][k]) > big:
                big, p = abs(w[i][k]), i
        if big == 0.0:
            return np.array(x), False
        if p != k:
            w[k], w[p] = w[p], w[k]
            x[k], x[p] = x[p], x[k]
        piv = w[k][k]
        for i in range(k + 1, 6):
            f = w[i][k] / piv
            if f != 0.0:
                for j in range(k + 1, 6):
                    w[i][j] -= f * w[k][j]
                x[i] -= f * x[k]
    for k in range(5, -1, -1):
        acc = x[k]
        for j in range(k + 1, 6):
            acc -= w[k][j] * x[j]
        x[k] = acc / w[k][k]
    return np.array(x), True


def _solve(module, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    x, work = np.empty(6), np.empty((7, 6))
    A0, b0 = A.copy(), b.copy()
    ok = module.solve6_into(A, b, work, x)
    assert np.array_equal(A, A0, equal_nan=True) and np.array_equal(b, b0)  # untouched
    return x, ok


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-6, 1.0, 1e6]),
       zeros=st.integers(0, 12))
def test_solve6_into_is_elimination_on_the_fly_bit_for_bit(seed: int, scale: float,
                                                            zeros: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(6, 6)) * scale
    A.flat[rng.choice(36, zeros, replace=False)] = 0.0      # exact zeros: skipped multipliers
    b = rng.normal(size=6)
    ref, ref_ok = _eliminate_on_the_fly(A, b)
    for module in (kernels, kernels.interpreted()):
        x, ok = _solve(module, A, b)
        assert ok == ref_ok
        if ok:
            assert np.array_equal(x, ref)
    if ref_ok and np.linalg.cond(A) < 1e8:
        # Normwise backward error |A x - b| <= c n eps |A| |x| (Gaussian elimination with
        # partial pivoting, small growth): the bound scales with |A| |x|, not |A| alone, which
        # was ~1e-6 too tight at scale 1e-6 (hypothesis found 3.3e-13 against 2.55e-13 there);
        # 1e-12 is ~4500 eps, far above n eps yet far below a wrong solve's residual.
        np.testing.assert_allclose(A @ ref, b, rtol=0,
                                   atol=1e-12 * np.abs(A).max() * np.abs(ref).max())


@pytest.mark.parametrize('pivot, ok', [(0.0, False), (1e-301, False), (1e-300, False),
                                       (math.nan, False), (1e-299, True), (1e-200, True)])
def test_one_pivot_rule(pivot: float, ok: bool) -> None:
    # The last pivot is ``pivot`` itself: a diagonal matrix needs no interchange.
    A = np.diag([2.0, 3.0, 1.0, 5.0, 4.0, pivot])
    b = np.ones(6)
    for module in (kernels, kernels.interpreted()):
        assert _solve(module, A, b)[1] is ok
        assert bool(module.solve6(A, b)[1]) is ok
        bound = module.frobenius_condition6_into(A, np.empty((6, 6)), np.empty((6, 6)))
        if not ok:                                # (an accepted 1e-299 overflows the bound)
            assert math.isinf(bound)
    assert (pivot > kernels.PIVOT_MIN) is ok


def test_pivot_rule_differs_from_exact_zero_only_below_pivot_min() -> None:
    # The reference (== 0.0) accepts a pivot of 1e-301 and a NaN; the one rule refuses both.
    A = np.diag([2.0, 3.0, 1.0, 5.0, 4.0, 1e-301])
    assert _eliminate_on_the_fly(A, np.ones(6))[1]
    assert not _solve(kernels, A, np.ones(6))[1]


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_frobenius_bound(seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(6, 6))
    inv = np.empty((6, 6))
    bound = kernels.frobenius_condition6_into(A, np.empty((6, 6)), inv)
    np.testing.assert_allclose(inv, np.linalg.inv(A), rtol=1e-9, atol=1e-9 * np.abs(inv).max())
    assert bound >= np.linalg.cond(A, 2) * (1 - 1e-12)
    np.testing.assert_allclose(bound, np.linalg.norm(A, 'fro') * np.linalg.norm(inv, 'fro'),
                               rtol=1e-14)
    py = kernels.interpreted().frobenius_condition6_into(A, np.empty((6, 6)), np.empty((6, 6)))
    assert py == bound
    A[2, 3] = math.inf
    assert math.isinf(kernels.frobenius_condition6_into(A, np.empty((6, 6)), inv))


# ----------------------------------------------- the plant workspace's record (named fields)

def test_workspace_record_tiles_the_workspace() -> None:
    """Each field has its own floats: in order, no overlap, the array filled to its last row."""
    dtype, shape = kernels.WORKSPACE, (kernels.WORKSPACE_ROWS, kernels.WORKSPACE_COLUMNS)
    assert kernels.plant_workspace().shape == shape and dtype.itemsize == 8 * shape[0] * shape[1]
    end = 0
    for name in dtype.names:
        sub, offset = dtype.fields[name][:2]
        assert offset == end and sub.base == np.float64, name
        end += sub.itemsize
    assert end == dtype.itemsize
    assert dtype.fields['spare'][0].itemsize < 8 * shape[1]     # less than one row left over


def test_workspace_record_is_a_view_of_the_workspace() -> None:
    ws = kernels.plant_workspace()
    rec = kernels.interpreted().workspace_record(ws)
    rec.jt[2, 3] = 5.0
    rec.valid = 1.0
    flat = ws.reshape(-1)
    assert flat[kernels.WORKSPACE.fields['jt'][1] // 8 + 2 * 6 + 3] == 5.0
    assert flat[kernels.WORKSPACE.fields['valid'][1] // 8] == 1.0
    assert np.count_nonzero(flat) == 2


def test_compiled_workspace_equals_interpreted_field_by_field(platform) -> None:
    """After steps with friction, every intermediate the compiled step left is CPython's."""
    py = kernels.interpreted()
    legs, consts = kernels.leg_table(platform), kernels.pack_platform(platform)
    rng = np.random.default_rng(3)
    x_c, x_p = np.zeros(12), np.zeros(12)
    ws_c, ws_p = kernels.plant_workspace(), py.plant_workspace()
    out_c, out_p = np.zeros((10, 6)), np.zeros((10, 6))
    for _ in range(4):
        cur = rng.uniform(-2.0, 2.0, 6)
        assert kernels.plant_advance_outputs(x_c, cur, 1e-3, 1, legs, consts, ws_c, out_c) \
            == py.plant_advance_outputs(x_p, cur, 1e-3, 1, legs, consts, ws_p, out_p) \
            == kernels.PLANT_OK
    rec_c, rec_p = py.workspace_record(ws_c), py.workspace_record(ws_p)
    for name in kernels.WORKSPACE.names:
        assert np.asarray(rec_c[name]).tobytes() == np.asarray(rec_p[name]).tobytes(), name
    assert rec_c.valid == 1.0 and np.count_nonzero(rec_c.jt) > 0


def test_ensure_loaded_names_an_unknown_group() -> None:
    """A group that is not one of ``kernels.PARTS`` is refused by name, before anything loads."""
    with pytest.raises(ValueError, match=r"unknown kernel parts \['plants'\].*plant_batch"):
        kernels.ensure_loaded(parts=('plant', 'plants'))
    assert set(kernels.PARTS) == {'plant', 'plant_batch', 'fk', 'feedforward'}
