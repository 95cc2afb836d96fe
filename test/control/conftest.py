"""Fixtures of the controller tests."""
from __future__ import annotations

import pytest

from stewart_model import build_platform, default_params


@pytest.fixture(scope='session')
def params():
    return default_params()


@pytest.fixture(scope='session')
def platform(params):
    return build_platform(params)
