"""Fixtures of the bag tests: synthetic bags (see synth_bags.py for the signals)."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import pytest

from synth_bags import write_synthetic_bag


@pytest.fixture
def synth_bag(tmp_path: Path) -> Callable[..., Path]:
    """Make synthetic bags: ``synth_bag(name, kind='heave'|'roll', perturb=0.0)`` -> bag path."""
    def make(name: str = 'run', kind: str = 'heave', perturb: float = 0.0) -> Path:
        return write_synthetic_bag(tmp_path / name, kind, perturb=perturb)
    return make
