"""Fixtures of the controller tests."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from stewart_model import build_platform, default_params

sys.path.insert(0, str(Path(__file__).resolve().parent))  # simple_plant helper


@pytest.fixture(scope='session')
def params():
    return default_params()


@pytest.fixture(scope='session')
def platform(params):
    return build_platform(params)
