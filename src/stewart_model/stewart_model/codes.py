"""Status codes the numpy paths and the compiled kernels share (imports nothing).

The forward kinematics' per-sample codes: :mod:`.forward_kinematics` reports them and
:mod:`.kernels` (the Newton iteration the controller runs) returns them, so they live below
both.
"""

from __future__ import annotations

__all__ = ['FK_OK', 'FK_NOT_CONVERGED', 'FK_SINGULAR', 'FK_INVALID_INPUT', 'FK_OUTSIDE_STROKE']

FK_OK = 0
FK_NOT_CONVERGED = 1
FK_SINGULAR = 2
FK_INVALID_INPUT = 3
FK_OUTSIDE_STROKE = 4
