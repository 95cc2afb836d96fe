"""How the kernels are compiled: numba's options, and the switch to run them interpreted.

Every module of :mod:`stewart_model.kernels` decorates its functions with :data:`njit` and
one of the option sets below. :func:`stewart_model.kernels.interpreted` loads the whole
package a second time under another name, with ``INTERPRETED_COPY`` set on that package
before its modules run: ``njit`` is then the identity and CPython runs the same source (the
reference the tests hold the compiled functions to, bit for bit).
"""

from __future__ import annotations

import sys

# error_model='numpy': a float division by zero is IEEE (inf / nan) instead of a per-division
# test that raises ZeroDivisionError (~5 % of the closed-loop step). Inputs are checked
# before the kernels and every result where it leaves them (finite state, status codes), so
# a non-finite value is reported there; the numbers are otherwise the same bit for bit.
_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}
# inline='always' (numba's typed-IR inlining) for the per-leg kernels and the feedforward's
# glue: called out of line, each array view handed over cost an atomic incref/decref pair and
# each tuple a copy through memory (~30 % of a batch feedforward sample, ~5 % of the closed
# loop's step). Inlining reorders no arithmetic: the results are the same bit for bit (the
# tests against the interpreted copy).
_JIT_INLINE = dict(_JIT, inline='always')

#: True in the copy :func:`~stewart_model.kernels.interpreted` loads (its package is marked
#: before its modules run).
_INTERPRETED = bool(getattr(sys.modules.get(__package__ or ''), 'INTERPRETED_COPY', False))
if _INTERPRETED:
    def njit(*args, **kwargs):          # noqa: D103  (the identity decorator)
        return args[0] if args and callable(args[0]) else (lambda f: f)
else:
    from numba import njit  # noqa: F401  (every kernel module imports it from here)
