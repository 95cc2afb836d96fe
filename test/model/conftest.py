"""Shared fixtures and hypothesis strategies for the stewart_model tests."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from hypothesis import strategies as st

from stewart_model import build_platform, default_params_path, load_params
from stewart_model.kinematics import check_workspace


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


# Poses of moderate size; property tests keep only those inside the stroke.
pose_strategy = st.tuples(
    st.floats(-0.12, 0.12), st.floats(-0.12, 0.12), st.floats(-0.12, 0.25),
    st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.3, 0.3),
).map(np.array)

twist_strategy = st.tuples(*[st.floats(-0.5, 0.5)] * 3, *[st.floats(-0.8, 0.8)] * 3).map(np.array)


def in_workspace(platform, pose) -> bool:
    return bool(check_workspace(platform, pose).all_in_workspace)
