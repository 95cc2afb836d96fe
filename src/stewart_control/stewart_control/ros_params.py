"""Parameter descriptors of the suite's nodes: one helper, so every parameter is declared alike.

Every node parameter carries a description with its unit and, where it has one, its range;
read-only where it cannot change at run time (STYLE.md, item 3).
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

__all__ = ['descriptor']


def descriptor(description: str, *, read_only: bool = True, fmin: float | None = None,
               fmax: float | None = None, imin: int | None = None,
               imax: int | None = None) -> ParameterDescriptor:
    """A ParameterDescriptor with an optional float range [fmin, fmax] or int range."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if fmin is not None and fmax is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(fmin),
                                                     to_value=float(fmax), step=0.0)]
    if imin is not None and imax is not None:
        d.integer_range = [IntegerRange(from_value=int(imin), to_value=int(imax), step=1)]
    return d
