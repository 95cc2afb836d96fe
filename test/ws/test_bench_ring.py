"""Smoke test of bench/bench_ring.py, so the benchmark cannot silently rot (no timing asserted)."""
from __future__ import annotations

import importlib.util
import math
import os
from pathlib import Path

import pytest

_BENCH = Path(__file__).resolve().parents[2] / 'bench' / 'bench_ring.py'


@pytest.mark.graph
@pytest.mark.parametrize('mode', [
    dict(raw=False, executor='single'),
    # the compiled hop loop on rcl, the plant's drive stepped in A, the controller's law and
    # a busy wait in B, each node spun in a thread beside the loop as a node would be
    dict(raw=True, executor='compiled', plant_step=True, controller_step=True,
         work_us=(0.0, 5.0), spun_node=True)],
    ids=['objects_single', 'compiled_plant'])
def test_two_process_ring_runs_and_leaves_no_children(ros_domain_id: int, mode: dict) -> None:
    spec = importlib.util.spec_from_file_location('bench_ring', _BENCH)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    result = bench.measure_ring(2, 0.5, extra_publishes=0, repeats=1, warmup_seconds=0.2,
                                domain_id=ros_domain_id, **mode)
    assert result['status'] == 'ok', result['message']
    assert math.isfinite(result['rounds_per_s']) and result['rounds_per_s'] > 0
    assert all(code is not None for code in result['child_exit_codes'])
    for pid in result['child_pids']:
        assert not os.path.exists(f'/proc/{pid}'), f'child {pid} still exists'
