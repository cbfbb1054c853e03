"""PCG64, numpy's default bit generator, stepped in compiled code.

A vector env's kernel draws each new episode's start from the env's own generator
(:mod:`quadenv.envs.batch`), so that an autoreset costs no Python. The generator's 128-bit state and
increment are held as four ``uint64``, the first ``ROW`` columns of a row of an array
(``STATE_HI``, ``STATE_LO``, ``INC_HI``, ``INC_LO``), and :func:`next_double` gives exactly the
numbers that ``numpy.random.Generator.random`` gives from that state, in the same order: PCG
XSL-RR 128/64 (O'Neill 2014) as numpy implements it. The state first advances by the 128-bit
linear congruential step ``state = state * MULTIPLIER + inc`` (mod 2^128); the output is then the
64-bit XOR of its halves rotated right by its top 6 bits, and a double takes its top 53 bits.
:func:`next_uint64` gives that raw 64-bit output (``BitGenerator.random_raw``), and
:func:`standard_normal` numpy's ``Generator.standard_normal``: numpy's 256-layer ziggurat
(``random_standard_normal`` of numpy's ``distributions.c``) over numpy's own tables.

numpy's float32 normals (``standard_normal(dtype=numpy.float32)``, ``random_standard_normal_f``)
draw 32-bit outputs: a 64-bit output gives its low half, and numpy keeps the high half for the
next one (the bit generator's ``has_uint32`` and ``uinteger``, the row's ``HAS_UINT32`` and
``UINTEGER``; the 64-bit draws leave them alone). :func:`normal32_pair` draws two from one 64-bit
output, :func:`normal32` one, each with the buffered half as numpy has it.

numpy keeps the ziggurat tables in C; numba ships an exact copy (``numba.np.random._constants``,
from numpy's ``ziggurat_constants.h``), which is what this module reads (an interpreted run
imports numba for it, a third of a second); without numba there is no normal draw. :func:`load`
and :func:`store` move a state, its buffered half with it, between a generator and a row.

The 128-bit arithmetic is written with 64-bit halves (numba has no 128-bit integers). Interpreted
(``QUADENV_DISABLE_JIT``), numpy warns of the intended wrap-around of ``uint64`` products and sums;
the callers then run it under ``numpy.errstate(over="ignore")`` (:data:`WRAP`).
"""

from __future__ import annotations

import math

import numpy as np

from quadenv import _jit
from quadenv._jit import njit

try:  # numpy's ziggurats for doubles and floats, as numba copies them from ziggurat_constants.h
    from numba.np.random._constants import fi_double as _FI
    from numba.np.random._constants import fi_float as _FI_F
    from numba.np.random._constants import ki_double as _KI
    from numba.np.random._constants import ki_float as _KI_F
    from numba.np.random._constants import wi_double as _WI
    from numba.np.random._constants import wi_float as _WI_F
    from numba.np.random._constants import ziggurat_nor_inv_r as _NOR_INV_R
    from numba.np.random._constants import ziggurat_nor_inv_r_f as _NOR_INV_R_F
    from numba.np.random._constants import ziggurat_nor_r as _NOR_R
    from numba.np.random._constants import ziggurat_nor_r_f as _NOR_R_F
except ImportError:  # pragma: no cover - without numba
    _FI = _KI = _WI = _FI_F = _KI_F = _WI_F = None
# a layer's width by layer | sign << 8: +w, then -w (the ziggurat's x is rabs times its layer's
# width, negated where the sign bit is set; negation is exact, so the product is numpy's)
_SIGNED_WI = None if _WI is None else np.concatenate([_WI, -_WI])
_SIGNED_WI_F = None if _WI_F is None else np.concatenate([_WI_F, -_WI_F])

STATE_HI, STATE_LO, INC_HI, INC_LO, HAS_UINT32, UINTEGER = range(6)
ROW = 6  # uint64 per generator: its state and increment, then numpy's buffered 32-bit half

_U = np.uint64
_I64 = np.int64
MULTIPLIER_HI, MULTIPLIER_LO = _U(0x2360ED051FC65DA4), _U(0x4385DF649FCCF645)
_MASK64 = (1 << 64) - 1
_LOW32 = _U(0xFFFFFFFF)
_S32, _S58, _S11, _S64, _S63, _S8 = _U(32), _U(58), _U(11), _U(64), _U(63), _U(8)
_LOW8, _MANTISSA = _U(0xFF), _U(0x000FFFFFFFFFFFFF)  # a ziggurat layer, the 52 bits of |x|
_LOW9, _S9 = _U(0x1FF), _U(9)  # a layer and the sign; the shift to |x|
_MANTISSA_F = _U(0x7FFFFF)  # the 23 bits of |x| of a float32 normal
FLOATS = np.float32(1.0 / 16777216.0)  # 2^-24: a float of [0, 1) is k * FLOATS (numpy's next_float)
_ZERO, _ONE = _U(0), _U(1)
DOUBLES = 9007199254740992.0  # 2^53: a double of [0, 1) is k / DOUBLES for an integer k
UNIT = 1.0 / DOUBLES

WRAP = {"over": "ignore"}  # numpy.errstate of interpreted callers: uint64 arithmetic wraps


def _mul_hi_halves(a, b):
    """The high 64 bits of the 128-bit product of two uint64, from their 32-bit halves."""
    a0, a1 = a & _LOW32, a >> _S32
    b0, b1 = b & _LOW32, b >> _S32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    middle = (p00 >> _S32) + (p01 & _LOW32) + (p10 & _LOW32)  # < 3 * 2^32: no carry lost
    return p11 + (p01 >> _S32) + (p10 >> _S32) + (middle >> _S32)


if _jit.ENABLED:  # pragma: no cover - with numba
    from llvmlite import ir as _ir
    from numba import types as _types
    from numba.extending import intrinsic as _intrinsic

    @_intrinsic
    def _mul_hi(typingctx, a, b):
        """The high 64 bits of the 128-bit product of two uint64, as one 128-bit multiply (x86-64's
        ``mul``, AArch64's ``umulh``): what :func:`_mul_hi_halves` computes, in a third of the time."""
        if not (a == _types.uint64 and b == _types.uint64):
            return None

        def codegen(context, builder, signature, args):
            wide = _ir.IntType(128)
            product = builder.mul(builder.zext(args[0], wide), builder.zext(args[1], wide))
            return builder.trunc(builder.lshr(product, _ir.Constant(wide, 64)), _ir.IntType(64))

        return _types.uint64(_types.uint64, _types.uint64), codegen

else:
    _mul_hi = _mul_hi_halves


@njit(inline="always")
def advance(state_hi, state_lo, inc_hi, inc_lo):
    """One step of the generator of state (state_hi, state_lo) and increment (inc_hi, inc_lo):
    (its 64-bit output, the new state_hi, the new state_lo). The one implementation of the step;
    the functions below hold the state in a row of an array, or, drawing many numbers at once,
    in local variables (which the compiler keeps in registers)."""
    low = state_lo * MULTIPLIER_LO + inc_lo  # mod 2^64
    carry = _ONE if low < inc_lo else _ZERO
    high = (
        _mul_hi(state_lo, MULTIPLIER_LO)
        + state_lo * MULTIPLIER_HI
        + state_hi * MULTIPLIER_LO
        + inc_hi
        + carry
    )
    x, rot = high ^ low, high >> _S58
    return (x >> rot) | (x << ((_S64 - rot) & _S63)), high, low


@njit(inline="always")
def next_uint64(rows, i):
    """The next 64-bit output of the generator in ``rows[i]``, whose state it advances: what
    ``Generator.bit_generator.random_raw()`` returns from that state."""
    out, high, low = advance(rows[i, STATE_HI], rows[i, STATE_LO], rows[i, INC_HI], rows[i, INC_LO])
    rows[i, STATE_HI] = high
    rows[i, STATE_LO] = low
    return out


@njit(inline="always")
def next_double(rows, i):
    """The next double in [0, 1) of the generator in ``rows[i]``, whose state it advances: what
    ``Generator.random()`` returns from that state (the top 53 bits of :func:`next_uint64`)."""
    return _double_of(next_uint64(rows, i))


@njit(inline="always")
def standard_normal(rows, i):
    """The next standard normal of the generator in ``rows[i]``, whose state it advances: what
    ``Generator.standard_normal()`` returns from that state.

    numpy's ziggurat: one 64-bit output gives the layer (low 8 bits), the sign (the next bit) and
    |x| (the 52 above); inside the layer's rectangle (99 % of draws) that is the number. Else layer
    0 draws from the tail beyond ``_NOR_R`` (Marsaglia's exponential method, with the sign from bit
    8 of |x|'s bits), and any other layer accepts x under the density's wedge or starts again. The
    logarithms of ``1 - u`` and the exponential are libm's, as numpy's.
    """
    x, high, low = normal_of_state(
        rows[i, STATE_HI], rows[i, STATE_LO], rows[i, INC_HI], rows[i, INC_LO]
    )
    rows[i, STATE_HI] = high
    rows[i, STATE_LO] = low
    return x


@njit(inline="always")
def _double_of(out):
    return float(_I64(out >> _S11)) * UNIT  # converted as signed: one instruction, exact


@njit(inline="always")
def normal_of_state(state_hi, state_lo, inc_hi, inc_lo):
    """:func:`standard_normal` of a state held in variables: (the normal, the new state_hi, the
    new state_lo). The rectangle's test is inlined into the caller; the rest of the ziggurat (1 %
    of draws) is :func:`_normal_beyond`, a call of its own: inlined, its logarithms and
    exponential would make the caller's loop keep its variables on the stack around them (measured:
    a quarter of the time of a loop of draws)."""
    r, state_hi, state_lo = advance(state_hi, state_lo, inc_hi, inc_lo)
    x, inside, _, _ = _rectangle(r)
    if inside:
        return x, state_hi, state_lo
    return _normal_beyond(r, state_hi, state_lo, inc_hi, inc_lo)


@njit(inline="always")
def _rectangle(r):
    """The ziggurat's first test of the 64-bit output r: (x, whether x lies in its layer's
    rectangle, where x is the normal; the layer; the bits of |x|). The sign bit (bit 8) picks the
    sign of the layer's width in ``_SIGNED_WI``: no instruction of its own."""
    idx = int(r & _LOW8)
    rabs = (r >> _S9) & _MANTISSA
    x = float(_I64(rabs)) * _SIGNED_WI[r & _LOW9]  # signed: one instruction, exact below 2^63
    return x, rabs < _KI[idx], idx, rabs


@njit(nogil=True)
def _normal_beyond(r, state_hi, state_lo, inc_hi, inc_lo):
    """The ziggurat from an output r outside its layer's rectangle (:func:`normal_of_state`)."""
    while True:
        x, inside, idx, rabs = _rectangle(r)
        if inside:
            return x, state_hi, state_lo
        if idx == 0:
            while True:
                u, state_hi, state_lo = advance(state_hi, state_lo, inc_hi, inc_lo)
                xx = -_NOR_INV_R * math.log1p(-_double_of(u))
                u, state_hi, state_lo = advance(state_hi, state_lo, inc_hi, inc_lo)
                yy = -math.log1p(-_double_of(u))
                if yy + yy > xx * xx:
                    x = -(_NOR_R + xx) if (rabs >> _S8) & _ONE else _NOR_R + xx
                    return x, state_hi, state_lo
        else:
            u, state_hi, state_lo = advance(state_hi, state_lo, inc_hi, inc_lo)
            if (_FI[idx - 1] - _FI[idx]) * _double_of(u) + _FI[idx] < math.exp(-0.5 * x * x):
                return x, state_hi, state_lo
        r, state_hi, state_lo = advance(state_hi, state_lo, inc_hi, inc_lo)


if _jit.ENABLED:  # pragma: no cover - with numba
    _log1pf = math.log1p  # compiled for a float32: libm's log1pf, numpy's npy_log1pf
else:
    import ctypes
    import ctypes.util

    _libm = ctypes.CDLL(ctypes.util.find_library("m"))
    _libm.log1pf.restype, _libm.log1pf.argtypes = ctypes.c_float, [ctypes.c_float]

    def _log1pf(x):
        """libm's log1pf, as compiled code and numpy call it (math.log1p would take a double)."""
        return np.float32(_libm.log1pf(x))


@njit(inline="always")
def _rectangle32(r):
    """:func:`_rectangle` of numpy's float32 ziggurat, for a 32-bit output r (in a uint64): (x,
    whether x lies in its layer's rectangle)."""
    rabs = (r >> _S9) & _MANTISSA_F
    x = np.float32(_I64(rabs)) * _SIGNED_WI_F[r & _LOW9]
    return x, rabs < _KI_F[r & _LOW8]


@njit(inline="always")
def _next_uint32(state_hi, state_lo, inc_hi, inc_lo, has, buffered):
    """numpy's next 32-bit output of a state held in variables: the buffered high half of the
    last 64-bit output if ``has``, else the low half of a new one, whose high half is buffered.
    (the output, state_hi, state_lo, has, buffered)."""
    if has:
        return buffered, state_hi, state_lo, _ZERO, buffered
    r, state_hi, state_lo = advance(state_hi, state_lo, inc_hi, inc_lo)
    return r & _LOW32, state_hi, state_lo, _ONE, r >> _S32


@njit(inline="always")
def normal32(state_hi, state_lo, inc_hi, inc_lo, has, buffered):
    """The next float32 standard normal of a state held in variables, what
    ``Generator.standard_normal(dtype=numpy.float32)`` returns: (the normal, state_hi, state_lo,
    has, buffered)."""
    r, state_hi, state_lo, has, buffered = _next_uint32(
        state_hi, state_lo, inc_hi, inc_lo, has, buffered
    )
    x, inside = _rectangle32(r)
    if inside:
        return x, state_hi, state_lo, has, buffered
    return _normal32_beyond(r, state_hi, state_lo, inc_hi, inc_lo, has, buffered)


@njit(inline="always")
def normal32_pair(state_hi, state_lo, inc_hi, inc_lo):
    """The next two float32 normals of a state with no buffered half, from the two halves of one
    64-bit output where both lie in their layers' rectangles (98.6 % of pairs): (x0, x1, True,
    state_hi, state_lo, has, buffered). Else (x0, x1, False, ...) with only x0 drawn, as
    :func:`normal32` draws it, and the state and buffered half after it."""
    r, state_hi, state_lo = advance(state_hi, state_lo, inc_hi, inc_lo)
    low, high = r & _LOW32, r >> _S32
    x0, inside0 = _rectangle32(low)
    x1, inside1 = _rectangle32(high)
    if inside0 and inside1:
        return x0, x1, True, state_hi, state_lo, _ZERO, high
    if not inside0:
        x0, state_hi, state_lo, has, high = _normal32_beyond(
            low, state_hi, state_lo, inc_hi, inc_lo, _ONE, high
        )
        return x0, x1, False, state_hi, state_lo, has, high
    return x0, x1, False, state_hi, state_lo, _ONE, high


@njit(nogil=True)
def _normal32_beyond(r, state_hi, state_lo, inc_hi, inc_lo, has, buffered):
    """numpy's float32 ziggurat from a 32-bit output r outside its layer's rectangle, its next
    outputs drawn as numpy's ``next_uint32`` and ``next_float`` draw them."""
    while True:
        rabs = (r >> _S9) & _MANTISSA_F
        idx = r & _LOW8
        x = np.float32(_I64(rabs)) * _SIGNED_WI_F[r & _LOW9]
        if rabs < _KI_F[idx]:
            return x, state_hi, state_lo, has, buffered
        if idx == _ZERO:
            while True:
                u, state_hi, state_lo, has, buffered = _next_uint32(
                    state_hi, state_lo, inc_hi, inc_lo, has, buffered
                )
                xx = -_NOR_INV_R_F * _log1pf(-(np.float32(_I64(u >> _S8)) * FLOATS))
                u, state_hi, state_lo, has, buffered = _next_uint32(
                    state_hi, state_lo, inc_hi, inc_lo, has, buffered
                )
                yy = -_log1pf(-(np.float32(_I64(u >> _S8)) * FLOATS))
                if yy + yy > xx * xx:
                    x = -(_NOR_R_F + xx) if (rabs >> _S8) & _ONE else _NOR_R_F + xx
                    return x, state_hi, state_lo, has, buffered
        else:
            u, state_hi, state_lo, has, buffered = _next_uint32(
                state_hi, state_lo, inc_hi, inc_lo, has, buffered
            )
            i = int(idx)
            f = (_FI_F[i - 1] - _FI_F[i]) * (np.float32(_I64(u >> _S8)) * FLOATS) + _FI_F[i]
            if f < math.exp(-0.5 * float(x) * float(x)):  # in doubles, as numpy's
                return x, state_hi, state_lo, has, buffered
        r, state_hi, state_lo, has, buffered = _next_uint32(
            state_hi, state_lo, inc_hi, inc_lo, has, buffered
        )


if _KI is None:  # pragma: no cover - without numba

    def standard_normal(rows, i):
        raise ModuleNotFoundError(
            "standard_normal reads numpy's ziggurat tables from numba (numba.np.random._constants)"
        )

    def normal32(state_hi, state_lo, inc_hi, inc_lo, has, buffered):
        raise ModuleNotFoundError(
            "normal32 reads numpy's ziggurat tables from numba (numba.np.random._constants)"
        )

    def normal32_pair(state_hi, state_lo, inc_hi, inc_lo):
        raise ModuleNotFoundError(
            "normal32_pair reads numpy's ziggurat tables from numba (numba.np.random._constants)"
        )


def _pcg64_state(generator: np.random.Generator) -> dict:
    state = generator.bit_generator.state
    if state.get("bit_generator") != "PCG64":
        raise ValueError(
            f"the kernel draws from PCG64 generators only, got {state.get('bit_generator')!r}"
        )
    return state


def load(generator: np.random.Generator, rows: np.ndarray, i: int) -> None:
    """Generator ``generator``'s state into row i of ``rows`` (a PCG64 generator, else
    ``ValueError``)."""
    state = _pcg64_state(generator)
    s, inc = state["state"]["state"], state["state"]["inc"]
    rows[i, :ROW] = (
        s >> 64,
        s & _MASK64,
        inc >> 64,
        inc & _MASK64,
        state["has_uint32"],
        state["uinteger"],
    )


def store(rows: np.ndarray, i: int, generator: np.random.Generator) -> None:
    """The state in row i of ``rows`` into ``generator`` (which then goes on from there)."""
    state = _pcg64_state(generator)
    hi, lo, inc_hi, inc_lo, has, buffered = (int(v) for v in rows[i, :ROW])
    state["state"] = {"state": hi << 64 | lo, "inc": inc_hi << 64 | inc_lo}
    state["has_uint32"], state["uinteger"] = has, buffered
    generator.bit_generator.state = state
