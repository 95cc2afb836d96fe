"""Hypothesis strategies of the model tests: poses and twists of moderate size."""
from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from stewart_model.kinematics import check_workspace

# Poses of moderate size; property tests keep only those inside the stroke.
pose_strategy = st.tuples(
    st.floats(-0.12, 0.12), st.floats(-0.12, 0.12), st.floats(-0.12, 0.25),
    st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.3, 0.3),
).map(np.array)

twist_strategy = st.tuples(*[st.floats(-0.5, 0.5)] * 3, *[st.floats(-0.8, 0.8)] * 3).map(np.array)


def in_workspace(platform, pose) -> bool:
    """Whether ``pose`` is inside the platform's workspace (every leg within its stroke)."""
    return bool(check_workspace(platform, pose).all_in_workspace)
