"""The kernel's PCG64 (quadenv.sim.pcg64) gives numpy's numbers and leaves numpy's state.

Facts from numpy itself: ``Generator.random``, ``Generator.standard_normal`` (of doubles and of
float32) and ``bit_generator.random_raw`` of a PCG64 generator, alone and interleaved, and its
``bit_generator.state`` after those draws (the buffered 32-bit half included); the 128-bit product
against Python's exact integers.
The interpreted run of the normal draws happens in a subprocess with ``QUADENV_DISABLE_JIT=1``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from quadenv import _jit
from quadenv.sim import pcg64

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


RAW, DOUBLE, NORMAL = range(3)  # the draws of draw_mixed


@_jit.njit
def draw_mixed(rows, i, kinds, out):
    """Draw ``kinds[k]`` into ``out[k]``: ``out`` is uint64, a double or normal as its bits."""
    numbers = out.view(np.float64)
    for k in range(kinds.size):
        if kinds[k] == RAW:
            out[k] = pcg64.next_uint64(rows, i)
        elif kinds[k] == DOUBLE:
            numbers[k] = pcg64.next_double(rows, i)
        else:
            numbers[k] = pcg64.standard_normal(rows, i)


def run_mixed(seed, kinds):
    rows = np.zeros((1, pcg64.ROW), dtype=np.uint64)
    pcg64.load(np.random.default_rng(seed), rows, 0)
    out = np.empty(len(kinds), dtype=np.uint64)
    with np.errstate(**pcg64.WRAP):
        draw_mixed(rows, 0, np.asarray(kinds, dtype=np.int64), out)
    return out, rows


def numpy_mixed(rng, kinds):
    """numpy's numbers for ``kinds``, one call each, in draw_mixed's uint64 form."""
    draws = {
        RAW: lambda: rng.bit_generator.random_raw(),
        DOUBLE: lambda: np.float64(rng.random()).view(np.uint64),
        NORMAL: lambda: np.float64(rng.standard_normal()).view(np.uint64),
    }
    return np.array([draws[kind]() for kind in kinds], dtype=np.uint64)


def normals(seed, count):
    out, rows = run_mixed(seed, [NORMAL] * count)
    return out.view(np.float64), rows


def mixed_kinds(seed, count):
    return np.random.default_rng(seed + 7).integers(0, 3, count)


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
    kinds = [pcg64._mul_hi_halves]  # the interpreted one, and the compiled 128-bit multiply
    if _jit.ENABLED:
        kinds.append(_jit.njit(lambda a, b: pcg64._mul_hi(a, b), cache=False))
    with np.errstate(**pcg64.WRAP):
        for mul_hi in kinds:
            for a in values:
                for b in (values[len(edges) + a % 50], *edges):
                    assert int(mul_hi(np.uint64(a), np.uint64(b))) == (a * b) >> 64


def test_a_generator_other_than_pcg64_is_refused():
    rows = np.zeros((1, pcg64.ROW), dtype=np.uint64)
    with pytest.raises(ValueError, match="PCG64"):
        pcg64.load(np.random.Generator(np.random.MT19937(0)), rows, 0)


@pytest.mark.parametrize("seed", SEEDS)
def test_next_uint64_gives_the_raw_outputs_of_the_bit_generator(seed):
    count = 2000 if _jit.ENABLED else 200
    out, rows = run_mixed(seed, [RAW] * count)
    rng = np.random.default_rng(seed)
    np.testing.assert_array_equal(out, rng.bit_generator.random_raw(count))
    other = np.random.default_rng(seed + 1)
    pcg64.store(rows, 0, other)
    assert other.bit_generator.state == rng.bit_generator.state


@pytest.mark.parametrize("seed", SEEDS)
def test_standard_normal_gives_the_numbers_of_generator_standard_normal(seed):
    count = 10**6 if _jit.ENABLED else 2000
    out, rows = normals(seed, count)
    rng = np.random.Generator(np.random.PCG64(seed))
    np.testing.assert_array_equal(out.view(np.uint64), rng.standard_normal(count).view(np.uint64))
    other = np.random.default_rng(seed + 1)
    pcg64.store(rows, 0, other)
    assert other.bit_generator.state == rng.bit_generator.state


@pytest.mark.parametrize("seed", SEEDS)
def test_interleaved_draws_give_numpys_interleaved_numbers(seed):
    kinds = mixed_kinds(seed, 20000 if _jit.ENABLED else 1000)
    out, rows = run_mixed(seed, kinds)
    rng = np.random.default_rng(seed)
    np.testing.assert_array_equal(out, numpy_mixed(rng, kinds))
    other = np.random.default_rng(seed + 1)
    pcg64.store(rows, 0, other)
    assert other.bit_generator.state == rng.bit_generator.state


@_jit.njit
def draw_counting_outputs(rows, i, out, outputs):
    """Normals into ``out``, and how many 64-bit outputs each took into ``outputs``."""
    probe = np.empty((1, pcg64.ROW), dtype=np.uint64)
    for k in range(out.size):
        probe[0, :] = rows[i, :]
        out[k] = pcg64.standard_normal(rows, i)
        taken = 0
        while probe[0, 0] != rows[i, 0] or probe[0, 1] != rows[i, 1]:
            pcg64.next_uint64(probe, 0)
            taken += 1
        outputs[k] = taken


DOUBLE_, NORMAL_, SINGLE32, PAIR32 = range(4)  # the draws of draw_floats


@_jit.njit
def draw_floats(rows, i, kinds, out):
    """Draw ``kinds[k]`` into row k of ``out`` (count, 2) from the state held in variables, as
    the kernel's noise does: a double, a double normal, one float32 normal, or two (from one
    output where no half is buffered, :func:`pcg64.normal32_pair`; the second column NaN for the
    others)."""
    high, low, inc_hi, inc_lo = rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3]
    has, buffered = rows[i, pcg64.HAS_UINT32], rows[i, pcg64.UINTEGER]
    for k in range(kinds.size):
        out[k, 1] = np.nan
        if kinds[k] == DOUBLE_:
            r, high, low = pcg64.advance(high, low, inc_hi, inc_lo)
            out[k, 0] = pcg64._double_of(r)
        elif kinds[k] == NORMAL_:
            out[k, 0], high, low = pcg64.normal_of_state(high, low, inc_hi, inc_lo)
        elif kinds[k] == SINGLE32 or has:
            out[k, 0], high, low, has, buffered = pcg64.normal32(high, low, inc_hi, inc_lo, has,
                                                                 buffered)  # fmt: skip
            if kinds[k] == PAIR32:
                out[k, 1], high, low, has, buffered = pcg64.normal32(high, low, inc_hi, inc_lo,
                                                                     has, buffered)  # fmt: skip
        else:
            x, y, pair, high, low, has, buffered = pcg64.normal32_pair(high, low, inc_hi, inc_lo)
            if not pair:
                y, high, low, has, buffered = pcg64.normal32(high, low, inc_hi, inc_lo, has,
                                                             buffered)  # fmt: skip
            out[k, 0], out[k, 1] = x, y
    rows[i, 0], rows[i, 1] = high, low
    rows[i, pcg64.HAS_UINT32], rows[i, pcg64.UINTEGER] = has, buffered


def run_floats(rng, kinds):
    rows = np.zeros((1, pcg64.ROW), dtype=np.uint64)
    pcg64.load(rng, rows, 0)
    out = np.empty((len(kinds), 2))
    with np.errstate(**pcg64.WRAP):
        draw_floats(rows, 0, np.asarray(kinds, dtype=np.int64), out)
    return out, rows


def numpy_floats(rng, kinds):
    """numpy's numbers for draw_floats' ``kinds``."""
    nan = np.nan
    draws = {
        DOUBLE_: lambda: (rng.random(), nan),
        NORMAL_: lambda: (rng.standard_normal(), nan),
        SINGLE32: lambda: (rng.standard_normal(dtype=np.float32), nan),
        PAIR32: lambda: tuple(rng.standard_normal(2, dtype=np.float32)),
    }
    return np.array([draws[kind]() for kind in kinds], dtype=np.float64)


def float_kinds(seed, count):
    return np.random.default_rng(seed + 9).integers(0, 4, count)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("buffered", [False, True])
def test_float32_normals_give_numpys_numbers_and_buffered_half(seed, buffered):
    # float32 normals one at a time and in pairs, between doubles and double normals (which
    # leave the buffered half alone); the generator starts with a half buffered or not
    rng = np.random.default_rng(seed)
    if buffered:
        rng.standard_normal(dtype=np.float32)
        assert rng.bit_generator.state["has_uint32"] == 1
    kinds = float_kinds(seed, 20000 if _jit.ENABLED else 1000)
    reference = np.random.default_rng(seed)
    reference.bit_generator.state = rng.bit_generator.state
    out, rows = run_floats(rng, kinds)
    np.testing.assert_array_equal(out, numpy_floats(reference, kinds))
    other = np.random.default_rng(seed + 1)
    pcg64.store(rows, 0, other)
    assert other.bit_generator.state == reference.bit_generator.state  # has_uint32, uinteger too


@pytest.mark.skipif(not _jit.ENABLED, reason="a million draws want compiled code")
def test_float32_pairs_through_the_tail_and_the_wedges_give_numpys_numbers():
    count = 10**6  # pairs
    out, _ = run_floats(np.random.default_rng(12), [PAIR32] * count)
    expected = np.random.default_rng(12).standard_normal(2 * count, dtype=np.float32)
    np.testing.assert_array_equal(out.ravel(), expected)
    tail = np.abs(expected) > pcg64._NOR_R_F
    assert 200 < tail.sum() < 1000  # about 2.6e-4 of the draws: the tail was drawn


def counted_normals(seed, count):
    rows = np.zeros((1, pcg64.ROW), dtype=np.uint64)
    pcg64.load(np.random.default_rng(seed), rows, 0)
    out, outputs = np.empty(count), np.empty(count, dtype=np.int64)
    with np.errstate(**pcg64.WRAP):
        draw_counting_outputs(rows, 0, out, outputs)
    return out, outputs


def branches(out, outputs):
    """Which draws came from the tail, and which the wedge test accepted at once.

    A draw inside a layer's rectangle takes one 64-bit output; the wedge test one double more (two
    outputs in all when it accepts at once); the tail (layer 0) at least two doubles, and lies
    beyond R."""
    tail = np.abs(out) > pcg64._NOR_R
    wedge = outputs == 2
    assert np.all(outputs[tail] >= 3)
    assert np.all(np.abs(out[wedge]) < pcg64._NOR_R)
    return tail, wedge


@pytest.mark.skipif(not _jit.ENABLED, reason="a million draws want compiled code")
def test_the_tail_and_the_wedges_are_drawn_and_give_numpys_numbers():
    count = 10**6
    out, outputs = counted_normals(11, count)
    np.testing.assert_array_equal(out, np.random.default_rng(11).standard_normal(count))
    tail, wedge = branches(out, outputs)
    assert 100 < tail.sum() < 500  # about 2.6e-4 of the draws
    assert 3000 < wedge.sum() < 15000  # most of the 0.8 % of draws outside the rectangles
    assert (outputs[~tail & ~wedge] > 1).any()  # a wedge rejects and the draw starts again


INTERPRETED = textwrap.dedent(
    """
    import sys
    import numpy as np
    from quadenv import _jit
    from tests.test_pcg64 import (
        PAIR32, counted_normals, float_kinds, mixed_kinds, run_floats, run_mixed
    )

    assert not _jit.ENABLED, "QUADENV_DISABLE_JIT=1 did not disable numba"
    seed = int(sys.argv[1])
    out, outputs = counted_normals(seed, 20000)
    floats = run_floats(np.random.default_rng(seed), [PAIR32] * 10000)[0]
    mixed_floats = run_floats(np.random.default_rng(seed), float_kinds(seed, 1000))[0]
    np.savez(sys.argv[2], normals=out, mixed=run_mixed(seed, mixed_kinds(seed, 1000))[0],
             floats=floats, mixed_floats=mixed_floats)
    """
)


@pytest.mark.skipif(not _jit.ENABLED, reason="numba is disabled in this process")
@pytest.mark.parametrize("seed", [3, 2**63 + 5])
def test_interpreted_draws_equal_the_compiled_ones(seed, tmp_path):
    assert hasattr(pcg64.standard_normal, "py_func")  # really compiled here
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "QUADENV_DISABLE_JIT": "1"}
    out = tmp_path / "out.npz"
    subprocess.run(
        [sys.executable, "-c", INTERPRETED, str(seed), str(out)],
        env=env, cwd=root, check=True, timeout=120,
    )  # fmt: skip
    interpreted = np.load(out)
    compiled, outputs = counted_normals(seed, 20000)
    tail, wedge = branches(compiled, outputs)
    assert tail.any() and wedge.any()  # the interpreted run took both branches too
    np.testing.assert_array_equal(interpreted["normals"].view(np.uint64), compiled.view(np.uint64))
    np.testing.assert_array_equal(interpreted["mixed"], run_mixed(seed, mixed_kinds(seed, 1000))[0])
    floats = run_floats(np.random.default_rng(seed), [PAIR32] * 10000)[0]
    assert (np.abs(floats) > pcg64._NOR_R_F).any()  # the float32 tail, through libm's log1pf
    np.testing.assert_array_equal(interpreted["floats"], floats)
    mixed = run_floats(np.random.default_rng(seed), float_kinds(seed, 1000))[0]
    np.testing.assert_array_equal(interpreted["mixed_floats"], mixed)
