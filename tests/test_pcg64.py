"""The kernel's PCG64 (quadenv.pcg64) gives numpy's numbers and leaves numpy's state.

Facts from numpy itself: ``Generator.random`` of a PCG64 generator, and its ``bit_generator.state``
after those draws; the 128-bit product against Python's exact integers.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadenv import _jit, pcg64

SEEDS = [0, 1, 2**32 - 1, 987654321, 2**63 + 5]


@_jit.njit
def draw(rows, i, out):
    for k in range(out.size):
        out[k] = pcg64.next_double(rows, i)


def run_draw(rows, i, count):
    out = np.empty(count)
    with np.errstate(**pcg64.WRAP):  # interpreted, numpy would warn of the wrap-around
        draw(rows, i, out)
    return out


@pytest.mark.parametrize("seed", SEEDS)
def test_next_double_gives_the_numbers_of_generator_random(seed):
    rng = np.random.default_rng(seed)
    rows = np.zeros((3, pcg64.ROW), dtype=np.uint64)
    pcg64.load(rng, rows, 1)
    count = 2000 if _jit.ENABLED else 200
    np.testing.assert_array_equal(run_draw(rows, 1, count), rng.random(count))
    assert not rows[[0, 2]].any()  # only its own row moves
    # the row now holds the state numpy reached: store gives it to another generator
    other = np.random.default_rng(seed + 1)
    pcg64.store(rows, 1, other)
    assert other.bit_generator.state == rng.bit_generator.state
    np.testing.assert_array_equal(other.random(5), rng.random(5))


def test_a_stored_state_keeps_the_generators_buffered_32_bits():
    rng = np.random.default_rng(3)
    rng.integers(0, 2**31, dtype=np.uint32)  # leaves half a 64-bit output in the generator
    before = rng.bit_generator.state
    assert before["has_uint32"] == 1
    rows = np.zeros((1, pcg64.ROW), dtype=np.uint64)
    pcg64.load(rng, rows, 0)
    pcg64.store(rows, 0, rng)
    assert rng.bit_generator.state == before


def test_high_half_of_the_product_is_exact():
    rng = np.random.default_rng(0)
    edges = [0, 1, 2**32 - 1, 2**32, 2**63, 2**64 - 1]
    values = edges + [int(v) for v in rng.integers(0, 2**64 - 1, 200, dtype=np.uint64)]
    mul_hi = getattr(pcg64._mul_hi, "py_func", pcg64._mul_hi)
    with np.errstate(**pcg64.WRAP):
        for a in values:
            for b in (values[len(edges) + a % 50], *edges):
                assert int(mul_hi(np.uint64(a), np.uint64(b))) == (a * b) >> 64


def test_a_generator_other_than_pcg64_is_refused():
    rows = np.zeros((1, pcg64.ROW), dtype=np.uint64)
    with pytest.raises(ValueError, match="PCG64"):
        pcg64.load(np.random.Generator(np.random.MT19937(0)), rows, 0)
