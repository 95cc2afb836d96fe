"""Shared fixtures of the stewart_model tests (strategies: ``support.strategies``)."""

from __future__ import annotations

import copy

import pytest
import yaml

from stewart_model import build_platform, default_params_path, load_params


@pytest.fixture(scope='session')
def params_dict():
    """The default parameter file as a plain dict (deep-copy before mutating)."""
    with open(default_params_path(), encoding='utf-8') as fh:
        return yaml.safe_load(fh)


@pytest.fixture
def fresh_dict(params_dict):
    """A mutable copy of the default parameters."""
    return copy.deepcopy(params_dict)


@pytest.fixture(scope='session')
def params():
    return load_params(default_params_path())


@pytest.fixture(scope='session')
def platform(params):
    return build_platform(params)


