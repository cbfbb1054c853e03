"""The building blocks that let the compiler run several envs per instruction.

``quadenv.sim.dynamics.sincos`` replaces the C library's sin and cos (calls that stop a loop from being
vectorised) by branch-free polynomials: it must agree with them. The batch integrator runs over
blocks of envs: a batch must give the same numbers whatever its size and wherever an env sits in
its block, and on x86 the stage loop must really be compiled to packed (SIMD) instructions.
"""

from __future__ import annotations

import math
import platform

import numpy as np
import pytest

from quadenv.sim import dynamics
from quadenv.sim.dynamics import sincos, step
from quadenv.sim.params import QuadParams

numba = pytest.importorskip("numba")


def _sincos_compiled():
    return numba.njit(lambda x: sincos(x))


ANGLES = np.concatenate(
    [
        np.linspace(-20.0, 20.0, 40001),
        np.random.default_rng(0).uniform(-1.6e6, 1.6e6, 20000),
        [0.0, -0.0, math.pi / 4, math.pi / 2, math.pi, 1.5 * math.pi, 1e-300, 5e-324],
        np.pi / 4 * np.arange(-64, 65),  # the quadrant edges
    ]
)


def test_sincos_agrees_with_the_c_library():
    f = _sincos_compiled()
    got = np.array([f(x) for x in ANGLES])
    np.testing.assert_allclose(got[:, 0], np.sin(ANGLES), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(got[:, 1], np.cos(ANGLES), rtol=0, atol=2.3e-16)
    # relative accuracy away from the zeros of sin and cos
    far = (np.abs(np.sin(ANGLES)) > 1e-3) & (np.abs(np.cos(ANGLES)) > 1e-3)
    assert np.max(np.abs(got[far, 0] / np.sin(ANGLES[far]) - 1)) < 5e-16
    assert np.max(np.abs(got[far, 1] / np.cos(ANGLES[far]) - 1)) < 5e-16


def test_sincos_exact_values_and_non_finite_inputs():
    f = _sincos_compiled()
    assert f(0.0) == (0.0, 1.0)
    s, c = f(1e-300)
    assert s == 1e-300 and c == 1.0
    for x in (math.inf, -math.inf, math.nan):
        s, c = f(x)
        assert math.isnan(s) and math.isnan(c)


def test_sincos_compiled_equals_interpreted():
    if not hasattr(sincos, "py_func"):
        pytest.skip("interpreted")
    f = _sincos_compiled()
    for x in ANGLES[::97]:
        assert f(x) == tuple(float(v) for v in sincos.py_func(x))


@pytest.mark.parametrize("n", [1, 63, 64, 65, 130])
def test_batch_does_not_depend_on_block_position(n):
    """Each env's step is the same whether it is alone, first, last or in the partial last block."""
    rng = np.random.default_rng(n)
    p = QuadParams()
    state = np.zeros((n, 12))
    state[:, 3:6] = rng.uniform(-0.6, 0.6, (n, 3))
    state[:, 6:12] = rng.uniform(-2.0, 2.0, (n, 6))
    omega = p.hover_omega + rng.uniform(-50.0, 50.0, (n, 4))
    for method in ("rk4", "euler"):
        batch = step(state, omega, 0.01, p, method=method, substeps=3)
        for i in (0, n // 2, n - 1):
            alone = step(state[i], omega[i], 0.01, p, method=method, substeps=3)
            np.testing.assert_array_equal(batch[i], alone)


def test_parallel_integration_equals_serial():
    rng = np.random.default_rng(3)
    p = QuadParams()
    n = 1000
    state = np.zeros((n, 12))
    state[:, 3:6] = rng.uniform(-0.5, 0.5, (n, 3))
    omega = p.hover_omega + rng.uniform(-30.0, 30.0, (n, 4))
    model = np.tile(p.as_array(), (n, 1))
    zero, floor = np.zeros((1, 3)), np.zeros(1)
    serial, parallel = state.copy(), state.copy()
    dynamics.integrate_batch(serial, omega, model, zero, zero, True, True, 0.01, 2, dynamics.RK4,
                             floor, 0.0)  # fmt: skip
    dynamics.integrate_batch_parallel(parallel, omega, model, zero, zero, True, True, 0.01, 2,
                                      dynamics.RK4, floor, 0.0, threads=3)  # fmt: skip
    np.testing.assert_array_equal(parallel, serial)


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86 mnemonics")
def test_the_stage_loop_is_vectorised():
    """A branch or a library call in the per-env physics would silently turn the stage loop back
    into one env per instruction (about 3x slower): its machine code must use packed doubles."""
    from quadenv import _jit

    if not _jit.ENABLED:
        pytest.skip("interpreted")
    # the same source compiled afresh with quadenv's options (cached code cannot be inspected)
    stage = numba.njit(error_model="numpy")(dynamics._stage.py_func)
    stage(np.zeros(dynamics.WORK_ROWS_SIZE * dynamics.BLOCK), 1, 1.0, 0.005, True, True)
    asm = stage.inspect_asm(stage.signatures[0])
    assert "mulpd" in asm and "divpd" in asm, "the stage loop was not vectorised"
    assert "maxpd" not in asm, "the plain stage loop computes the ground effect"
    ground = numba.njit(error_model="numpy")(dynamics._stage_ground.py_func)
    ground(np.zeros(dynamics.WORK_ROWS_SIZE * dynamics.BLOCK), 1, 1.0, 0.005, True, True, 0.1)
    asm = ground.inspect_asm(ground.signatures[0])
    assert "mulpd" in asm and "maxpd" in asm, "the stage loop with the ground effect was not vectorised"
