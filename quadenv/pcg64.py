"""PCG64, numpy's default bit generator, stepped in compiled code.

A vector env's kernel draws each new episode's start from the env's own generator
(:mod:`quadenv.envs.batch`), so that an autoreset costs no Python. The generator's 128-bit state and
increment are held as four ``uint64``, the first ``ROW`` columns of a row of an array
(``STATE_HI``, ``STATE_LO``, ``INC_HI``, ``INC_LO``), and :func:`next_double` gives exactly the
numbers that ``numpy.random.Generator.random`` gives from that state, in the same order: PCG
XSL-RR 128/64 (O'Neill 2014) as numpy implements it. The state first advances by the 128-bit
linear congruential step ``state = state * MULTIPLIER + inc`` (mod 2^128); the output is then the
64-bit XOR of its halves rotated right by its top 6 bits, and a double takes its top 53 bits.
:func:`load` and :func:`store` move a state between a generator and a row.

The 128-bit arithmetic is written with 64-bit halves (numba has no 128-bit integers). Interpreted
(``QUADENV_DISABLE_JIT``), numpy warns of the intended wrap-around of ``uint64`` products and sums;
the callers then run it under ``numpy.errstate(over="ignore")`` (:data:`WRAP`).
"""

from __future__ import annotations

import numpy as np

from quadenv._jit import njit

STATE_HI, STATE_LO, INC_HI, INC_LO = range(4)
ROW = 4  # uint64 per generator

_U = np.uint64
MULTIPLIER_HI, MULTIPLIER_LO = _U(0x2360ED051FC65DA4), _U(0x4385DF649FCCF645)
_MASK64 = (1 << 64) - 1
_LOW32 = _U(0xFFFFFFFF)
_S32, _S58, _S11, _S64, _S63 = _U(32), _U(58), _U(11), _U(64), _U(63)
_ZERO, _ONE = _U(0), _U(1)
DOUBLES = 9007199254740992.0  # 2^53: a double of [0, 1) is k / DOUBLES for an integer k
UNIT = 1.0 / DOUBLES

WRAP = {"over": "ignore"}  # numpy.errstate of interpreted callers: uint64 arithmetic wraps


@njit(inline="always")
def _mul_hi(a, b):
    """The high 64 bits of the 128-bit product of two uint64, from their 32-bit halves."""
    a0, a1 = a & _LOW32, a >> _S32
    b0, b1 = b & _LOW32, b >> _S32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    middle = (p00 >> _S32) + (p01 & _LOW32) + (p10 & _LOW32)  # < 3 * 2^32: no carry lost
    return p11 + (p01 >> _S32) + (p10 >> _S32) + (middle >> _S32)


@njit(inline="always")
def next_double(rows, i):
    """The next double in [0, 1) of the generator in ``rows[i]``, whose state it advances: what
    ``Generator.random()`` returns from that state."""
    state_hi, state_lo = rows[i, STATE_HI], rows[i, STATE_LO]
    inc_hi, inc_lo = rows[i, INC_HI], rows[i, INC_LO]
    low = state_lo * MULTIPLIER_LO + inc_lo  # mod 2^64
    carry = _ONE if low < inc_lo else _ZERO
    high = (
        _mul_hi(state_lo, MULTIPLIER_LO) + state_lo * MULTIPLIER_HI + state_hi * MULTIPLIER_LO
        + inc_hi + carry
    )  # fmt: skip
    rows[i, STATE_HI], rows[i, STATE_LO] = high, low
    x, rot = high ^ low, high >> _S58
    out = (x >> rot) | (x << ((_S64 - rot) & _S63))
    return float(out >> _S11) * UNIT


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
    state = _pcg64_state(generator)["state"]
    s, inc = state["state"], state["inc"]
    rows[i, :ROW] = (s >> 64, s & _MASK64, inc >> 64, inc & _MASK64)


def store(rows: np.ndarray, i: int, generator: np.random.Generator) -> None:
    """The state in row i of ``rows`` into ``generator`` (which then goes on from there)."""
    state = _pcg64_state(generator)
    hi, lo, inc_hi, inc_lo = (int(v) for v in rows[i, :ROW])
    state["state"] = {"state": hi << 64 | lo, "inc": inc_hi << 64 | inc_lo}
    generator.bit_generator.state = state
