"""The fused env kernel gives the same numbers compiled and interpreted (to 1e-12).

The interpreted rollout runs in a subprocess with ``QUADENV_DISABLE_JIT=1``; both runs fly the same
seeded vector envs with the same actions, in every action mode and both tasks, with wind, a motor
lag and domain randomisation on, so that every branch of the kernel is exercised; and without
disturbances, where the kernel draws the autoresets' starts from each env's generator, with float32
actions (read as they are); and with an action history under command latency.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("numba")

SCRIPT = textwrap.dedent(
    """
    import sys
    import gymnasium as gym
    import numpy as np
    import quadenv
    from quadenv import _jit

    CASES = [
        ("quadenv/Hover-v0", "rotor_speeds"),
        ("quadenv/Hover-v0", "thrust_torque"),
        ("quadenv/Hover-v0", "thrust_rates"),
        ("quadenv/Checkpoint-v0", "thrust_torque"),
    ]
    DISTURBANCES = {"wind_velocity": (0.5, 0.0, 0.0), "gust_std": 0.3, "motor_tau": 0.03,
                    "mass_range": 0.1, "inertia_range": 0.1}

    def rollout(env_id, mode, disturbances=DISTURBANCES, dtype=np.float64, max_steps=15, **kw):
        envs = gym.make_vec(env_id, num_envs=3, action_mode=mode, substeps=2,
                            disturbances=disturbances, max_episode_steps=max_steps, **kw)
        obs, _ = envs.reset(seed=5)
        rng = np.random.default_rng(1)
        out = [obs.astype(np.float64)]
        for _ in range(25):
            obs, reward, term, trunc, info = envs.step(rng.uniform(-0.7, 0.7, (3, 4)).astype(dtype))
            out += [obs.astype(np.float64), reward, term.astype(float), info["state"].ravel()]
        return np.concatenate([np.ravel(x) for x in out])

    results = {f"{i}": rollout(*case) for i, case in enumerate(CASES)}
    results["kernel draws"] = rollout("quadenv/Hover-v0", "thrust_torque", None, np.float32, 3)
    results["action history"] = rollout("quadenv/Hover-v0", "thrust_rates",
                                        {**DISTURBANCES, "action_delay": 2}, action_history=6)
    results["error integral"] = rollout("quadenv/Checkpoint-v0", "thrust_rates",
                                        {**DISTURBANCES, "observation_delay": 1,
                                         "observation_noise_std": 0.01},
                                        error_integral=0.3, error_integral_radius=1.7)
    if __name__ == "__main__":
        assert not _jit.ENABLED, "QUADENV_DISABLE_JIT=1 did not disable numba"
        np.savez(sys.argv[1], **results)
    """
)


def test_env_kernel_compiled_equals_interpreted(tmp_path):
    from quadenv import _jit

    if not _jit.ENABLED:
        pytest.skip("numba disabled: nothing compiled to compare with")
    namespace: dict = {"__name__": "compiled"}
    exec(compile(SCRIPT, "<rollout>", "exec"), namespace)
    compiled = namespace["results"]
    out = tmp_path / "interpreted.npz"
    env = {**os.environ, "QUADENV_DISABLE_JIT": "1"}
    subprocess.run([sys.executable, "-c", SCRIPT, str(out)], check=True, env=env, timeout=300)
    interpreted = np.load(out)
    for key, value in compiled.items():
        np.testing.assert_allclose(interpreted[key], value, rtol=1e-12, atol=1e-12, err_msg=key)
