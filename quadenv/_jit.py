"""The one place that knows about numba's JIT (:mod:`quadenv._aot` builds the env step ahead of
time with numba's ``pycc``, from the same functions).

Every compiled function of quadenv is plain Python decorated with :func:`njit`. Setting the
environment variable ``QUADENV_DISABLE_JIT=1`` (or running without numba installed) leaves them as
plain Python, which is how the tests show that compiled and interpreted code agree.
"""

from __future__ import annotations

import os

DISABLED = os.environ.get("QUADENV_DISABLE_JIT", "0") not in ("", "0")

try:  # pragma: no cover - exercised by the presence or absence of numba
    if DISABLED:
        raise ImportError
    import numba as _numba

    ENABLED = True
except ImportError:  # pragma: no cover
    _numba = None
    ENABLED = False


def njit(*args, **kwargs):
    """``numba.njit`` with quadenv's settings (cached, no fast-math), or the identity without numba.

    fast-math stays off: it would let the compiler reorder floating-point sums, and compiled and
    interpreted results must agree to rounding. The per-env building blocks are marked
    ``inline="always"``: inlined into the batch loops, numba drops the reference counting of the
    array views they take, which otherwise costs more than the physics (docs/performance.md).
    """
    if not ENABLED:
        if args and callable(args[0]):
            return args[0]
        return lambda f: f
    options = {"cache": True, "error_model": "numpy", **kwargs}
    if args and callable(args[0]):
        return _numba.njit(**options)(args[0])
    return _numba.njit(*args, **options)


def prange(*args):
    """``numba.prange`` in compiled code (a parallel loop under ``parallel=True``); ``range`` when
    interpreted."""
    return range(*args)


if ENABLED:  # pragma: no cover - with numba
    prange = _numba.prange
