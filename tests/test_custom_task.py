"""A task written outside quadenv (docs/examples/land_on_pad.py) works as the shipped ones do:
gymnasium's and SB3's checkers, the native vector env (env i = a single env seeded s + i), its
termination and reward terms as declared, and the same numbers compiled and interpreted.

The interpreted run happens in a subprocess with ``QUADENV_DISABLE_JIT=1``.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

from quadenv import QuadParams
from quadenv.sim.actions import encode_thrust_torque

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "land_on_pad.py"
ENV_ID = "landing/LandOnPad-v0"


def load_example():
    """The example module, registered in sys.modules under its name (gymnasium's entry points
    name it), with its env registered."""
    if "land_on_pad" not in sys.modules:
        spec = importlib.util.spec_from_file_location("land_on_pad", EXAMPLE)
        module = importlib.util.module_from_spec(spec)
        sys.modules["land_on_pad"] = module
        spec.loader.exec_module(module)
    module = sys.modules["land_on_pad"]
    module.register()
    return module


land = load_example()


def test_gymnasium_check_env():
    check_env(gym.make(ENV_ID).unwrapped, skip_render_check=True)


def test_sb3_check_env():
    env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env_checker.check_env(gym.make(ENV_ID).unwrapped, warn=True)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_follows_single_envs_through_autoresets(mode):
    """Env i of the vector env is a single env seeded s + i, through episodes that end (a
    40-step limit, and tilts under random actions) and start again as the autoreset mode says: NEXT_STEP,
    the step after an end is the single env's reset (its action ignored, reward 0, neither flag);
    SAME_STEP, the end's step returns the next episode's first observation, with the last one in
    ``final_obs``. Each single env resets without a seed, from its generator, as the vector env's
    env does."""
    n, seed, limit, steps = 8, 11, 40, 100
    envs = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=limit, autoreset_mode=mode)  # fmt: skip
    singles = [gym.make(ENV_ID, max_episode_steps=limit) for _ in range(n)]
    obs, _ = envs.reset(seed=seed)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(env.reset(seed=seed + i)[0], obs[i])
    rng = np.random.default_rng(0)
    ended = np.zeros(n, dtype=bool)  # NEXT_STEP: the env's episode ended at the last step
    ends = np.zeros(n, dtype=int)  # per env
    terminations = 0
    for _ in range(steps):
        actions = rng.uniform(-1.0, 1.0, (n, 4)).astype(np.float32)
        obs, reward, terminated, truncated, info = envs.step(actions)
        assert envs.observation_space.contains(obs)
        for i, env in enumerate(singles):
            if ended[i]:  # NEXT_STEP's reset step
                np.testing.assert_array_equal(env.reset()[0], obs[i])
                assert (reward[i], terminated[i], truncated[i]) == (0.0, False, False)
                ended[i] = False
                continue
            o, r, te, tr, inf = env.step(actions[i])
            assert (r, te, tr) == (reward[i], terminated[i], truncated[i])
            assert inf["is_success"] == info["is_success"][i]
            if not (te or tr):
                np.testing.assert_array_equal(o, obs[i])
                continue
            ends[i] += 1
            terminations += bool(te)
            if mode == AutoresetMode.NEXT_STEP:
                np.testing.assert_array_equal(o, obs[i])  # the last observation; reset next step
                ended[i] = True
            else:
                assert info["_final_obs"][i]
                np.testing.assert_array_equal(o, info["final_obs"][i])
                np.testing.assert_array_equal(env.reset()[0], obs[i])
    # every env through two autoresets at least (the limit sees to it), some after a tilt
    assert ends.min() >= 2 and 1 <= terminations < ends.sum()
    assert set(info["reward_terms"]) - {f"_{t}" for t in land.TERMS} == set(land.TERMS)


def descend(env, state, steps=800):
    """A vertical descent straight down onto the pad: the thrust tracks a sink rate that slows
    with the height (no torque: a level start stays level). Returns the last step's outputs."""
    p = QuadParams()
    obs, _ = env.reset(options={"state": state})
    layout = env.unwrapped.observation_layout
    for _ in range(steps):
        height, vz = -obs[layout["pad_error"]][2], obs[layout["velocity"]][2]
        vz_ref = -min(0.5, max(0.1, height))  # [m/s]
        thrust = p.hover_thrust + p.m * 4.0 * (vz_ref - vz)
        obs, reward, terminated, truncated, info = env.step(encode_thrust_torque([thrust, 0, 0, 0], p))
        assert env.observation_space.contains(obs)
        assert set(info["reward_terms"]) == set(land.TERMS)
        assert np.isclose(sum(info["reward_terms"].values()), reward)
        if terminated or truncated:
            break
    return obs, reward, terminated, truncated, info


def test_scripted_descent_lands():
    env = gym.make(ENV_ID, pad=(0.5, -0.5, 0.3))
    state = np.zeros(12)
    state[0:3] = 0.5, -0.5, 1.8  # 1.5 m above the pad, at rest and level
    _, reward, terminated, truncated, info = descend(env, state)
    assert terminated and not truncated
    assert info["termination_reason"] == "success" and info["is_success"]
    assert info["reward_terms"]["landed"] == 200.0 and reward > 190.0
    assert info["reward_terms"]["crash"] == 0.0


def test_at_rest_on_the_pad_is_success_and_the_floor_out_of_bounds():
    env = gym.make(ENV_ID)
    state = np.zeros(12)
    state[0:3] = 0.02, -0.03, 0.55  # 5 cm above the pad at (0, 0, 0.5)
    hover = encode_thrust_torque([QuadParams().hover_thrust, 0, 0, 0], QuadParams())
    env.reset(seed=0, options={"state": state})
    _, _, terminated, _, info = env.step(hover)
    assert terminated and info["termination_reason"] == "success"
    state[2] = 0.46  # above the floor (5 cm below the pad), but off the pad and sinking
    state[0], state[8] = 0.5, -3.0  # through the floor within the step
    env.reset(options={"state": state})
    _, reward, terminated, _, info = env.step(hover)
    assert terminated and info["termination_reason"] == "out_of_bounds"
    assert info["reward_terms"]["crash"] == -50.0 and not info["is_success"]


def test_reset_options_and_configuration():
    env = gym.make(ENV_ID, reward={"landed": 10.0}, pad_radius=0.2)
    assert env.unwrapped.task.reward.landed == 10.0 and env.unwrapped.task.reward.crash == 50.0
    obs, _ = env.reset(seed=1, options={"pad": (2.0, 1.0, 0.0)})
    pad_error = obs[env.unwrapped.observation_layout["pad_error"]]
    assert np.all(np.abs(pad_error - (0.0, 0.0, -1.5)) <= 0.2 + 1e-6)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"target": (0, 0, 1)})
    with pytest.raises(ValueError, match="unknown LandTask key"):
        gym.make(ENV_ID, target=(0, 0, 1))


ROLLOUT = textwrap.dedent(
    """
    import sys
    import numpy as np
    import gymnasium as gym
    sys.path.insert(0, sys.argv[1])
    import land_on_pad
    from quadenv import _jit
    land_on_pad.register()
    envs = gym.make_vec("landing/LandOnPad-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        max_episode_steps=12, substeps=2)
    obs, _ = envs.reset(seed=3)
    rng = np.random.default_rng(2)
    out = [obs.astype(np.float64)]
    for _ in range(30):
        obs, reward, term, trunc, info = envs.step(rng.uniform(-0.5, 0.5, (3, 4)))
        out += [obs.astype(np.float64), reward, term.astype(float), info["state"].ravel()]
    assert _jit.ENABLED == (sys.argv[3] == "compiled")
    np.save(sys.argv[2], np.concatenate([np.ravel(x) for x in out]))
    """
)


def test_compiled_equals_interpreted(tmp_path):
    pytest.importorskip("numba")
    runs = {}
    for name, flag in (("compiled", "0"), ("interpreted", "1")):
        path = tmp_path / f"{name}.npy"
        env = {**os.environ, "QUADENV_DISABLE_JIT": flag}
        subprocess.run([sys.executable, "-c", ROLLOUT, str(EXAMPLE.parent), str(path), name],
                       env=env, check=True, timeout=600)  # fmt: skip
        runs[name] = np.load(path)
    np.testing.assert_allclose(runs["interpreted"], runs["compiled"], rtol=0, atol=1e-12)


def test_a_reason_of_the_task_s_own_ends_the_episode_single_and_vector():
    """hard_landing, declared by the example alone, gets the code after the shared ones, and the
    single and the vector env report it by name."""
    from quadenv.tasks.base import termination_code
    from quadenv.tasks.terms import TERMINATION_REASONS

    assert land.LandTask.reason_names() == (*TERMINATION_REASONS, "hard_landing")
    assert land.HARD_LANDING == len(TERMINATION_REASONS)
    assert termination_code(land.REASONS, "tilt") == TERMINATION_REASONS.index("tilt")
    state = np.zeros(12)
    state[0:3] = 0.02, -0.03, 0.55  # 5 cm above the pad at (0, 0, 0.5), on it horizontally
    state[8] = -2.0  # sinking at 2 m/s: above hard_landing_speed (1 m/s)
    hover = encode_thrust_torque([QuadParams().hover_thrust, 0, 0, 0], QuadParams())
    env = gym.make(ENV_ID)
    env.reset(seed=0, options={"state": state})
    _, reward, terminated, _, info = env.step(hover)
    assert terminated and info["termination_reason"] == "hard_landing"
    assert info["reward_terms"]["crash"] == -50.0 and not info["is_success"]
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
    states = np.stack([state, state])
    states[1, 8] = -0.1  # slow: a success
    envs.reset(seed=0, options={"state": states})
    _, rewards, terminated, _, info = envs.step(np.stack([hover, hover]))
    assert terminated.all() and list(info["termination_reason"]) == ["hard_landing", "success"]
    assert rewards[0] == reward


def test_termination_reasons_are_checked():
    from quadenv.tasks.base import Task, termination_code

    with pytest.raises(ValueError, match="reason must be one of"):
        termination_code(land.REASONS, "landed_upside_down")
    for reasons in (("tilt", "tilt"), ("tilt", ""), ["tilt"]):
        with pytest.raises(ValueError, match="termination_reasons must be a tuple"):
            type("Bad", (Task,), {"termination_reasons": reasons})
