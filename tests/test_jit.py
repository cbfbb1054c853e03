"""Compiled (numba) and interpreted code give the same numbers.

The interpreted run happens in a subprocess with ``QUADENV_DISABLE_JIT=1`` (the switch is read at
import), on inputs saved to a temporary .npz; its results are compared with this process's compiled
ones to 1e-12 relative.
"""

from __future__ import annotations

import inspect
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("numba")

from quadenv import _jit
from quadenv.sim.dynamics import state_derivative, step
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import mix, rotor_wrench

SCRIPT = textwrap.dedent(
    """
    import sys
    import numpy as np
    from quadenv import _jit
    from quadenv.sim.dynamics import state_derivative, step
    from quadenv.sim.rotors import mix, rotor_wrench

    assert not _jit.ENABLED, "QUADENV_DISABLE_JIT=1 did not disable numba"
    inputs = np.load(sys.argv[1])
    np.savez(sys.argv[2], **compute(**inputs))
    """
)


def compute(states, omegas, model, force, torque, wrench):
    """What both runs compute (also pasted into the subprocess)."""
    mixed, saturated = mix(wrench, model, return_saturated=True)
    return {
        "derivative": state_derivative(states, omegas, model, force=force, torque=torque),
        "rk4": step(states, omegas, 0.01, model, substeps=3, force=force, torque=torque),
        "euler": step(states, omegas, 0.01, model, method="euler", substeps=3, force=force),
        "wrench": rotor_wrench(omegas, model),
        "mix": mixed,
        "saturated": saturated,
    }


def make_inputs(n=64, seed=0):
    rng = np.random.default_rng(seed)
    base = QuadParams()
    model = np.stack(
        [
            base.replace(
                m=base.m * rng.uniform(0.8, 1.2),
                k=base.k * rng.uniform(0.8, 1.2),
                Ax=rng.uniform(0, 0.5),
                omega_min=rng.choice([0.0, 100.0]),
            ).as_array()
            for _ in range(n)
        ]
    )
    states = np.concatenate(
        [rng.normal(size=(n, 3)), rng.uniform(-1.2, 1.2, (n, 3)), rng.normal(size=(n, 3)),
         rng.uniform(-4, 4, (n, 3))],
        axis=1,
    )  # fmt: skip
    wrench = np.column_stack(
        [rng.uniform(-2, 12, n), rng.normal(0, 0.4, n), rng.normal(0, 0.4, n), rng.normal(0, 0.1, n)]
    )  # about half of these saturate
    return {
        "states": states,
        "omegas": rng.uniform(100, 880, (n, 4)),
        "model": model,
        "force": rng.normal(0, 0.5, (n, 3)),
        "torque": rng.normal(0, 1e-3, (n, 3)),
        "wrench": wrench,
    }


@pytest.mark.skipif(not _jit.ENABLED, reason="numba is disabled in this process")
def test_compiled_equals_interpreted(tmp_path):
    from quadenv.sim import dynamics

    assert hasattr(dynamics.derivative_batch, "py_func")  # really compiled here
    inputs = make_inputs()
    np.savez(tmp_path / "inputs.npz", **inputs)
    script = inspect.getsource(compute) + SCRIPT
    env = {**os.environ, "QUADENV_DISABLE_JIT": "1"}
    subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "inputs.npz"), str(tmp_path / "out.npz")],
        env=env,
        check=True,
        timeout=120,
    )
    interpreted = np.load(tmp_path / "out.npz")
    compiled = compute(**inputs)
    assert 0 < compiled["saturated"].sum() < len(compiled["saturated"])
    for name, value in compiled.items():
        if name == "saturated":
            np.testing.assert_array_equal(interpreted[name], value)
        else:
            np.testing.assert_allclose(interpreted[name], value, rtol=1e-12, atol=1e-12, err_msg=name)
