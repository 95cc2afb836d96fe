"""Exception hierarchy of the stewart model.

Every error raised by :mod:`stewart_model` derives from :class:`StewartError`, so
a node can catch the whole family at its boundary and log it once. Messages name
the offending value and the valid range.
"""

from __future__ import annotations

__all__ = [
    'StewartError',
    'ParameterError',
    'InvalidInputError',
    'UnreachablePoseError',
    'StrokeLimitError',
    'SingularConfigurationError',
    'ConvergenceError',
]


class StewartError(Exception):
    """Base class of all errors raised by the stewart model."""


class ParameterError(StewartError, ValueError):
    """A platform parameter is missing, unknown, non-finite or inconsistent.

    The message names the dotted field path (e.g. ``stroke.min_actuated_length_m``)
    and the bad value.
    """


class InvalidInputError(StewartError, ValueError):
    """A numeric input (pose, twist, lengths, ...) has a bad shape or is not finite."""


class UnreachablePoseError(StewartError):
    """A pose cannot be reached by the mechanism."""


class StrokeLimitError(UnreachablePoseError):
    """A pose needs an actuated leg length outside the stroke limits."""


class SingularConfigurationError(StewartError):
    """The leg Jacobian is (numerically) singular at the requested configuration."""


class ConvergenceError(StewartError):
    """An iterative solver (forward kinematics) did not converge."""
