"""The shipped YAML configs build their envs; a typo anywhere in a config raises and names it."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv.config import env_config

pytest.importorskip("yaml")
CONFIGS = sorted((Path(__file__).parents[1] / "configs" / "envs").glob("*.yaml"))


def test_configs_exist():
    assert len(CONFIGS) >= 3


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_config_builds_single_and_vector_env(path):
    env_id, kwargs = env_config(path)
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.step(env.action_space.sample())
    venv = gym.make_vec(env_id, num_envs=2, **kwargs)
    obs, _ = venv.reset(seed=0)
    venv.step(np.zeros((2, 4), dtype=np.float32))
    # what the file says is what the env runs
    for key, value in kwargs.items():
        if key == "disturbances":
            for name, setting in value.items():
                got = getattr(env.unwrapped.disturbances, name)
                assert np.allclose(got, setting), name


def test_unknown_keys_raise(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("id: quadenv/Hover-v0\nkwarg: {}\n")
    with pytest.raises(ValueError, match="kwarg"):
        env_config(path)
    path.write_text("id: quadenv/Hover-v0\nkwargs:\n  disturbances:\n    gust_sd: 0.1\n")
    env_id, kwargs = env_config(path)
    with pytest.raises(ValueError, match="gust_sd"):
        gym.make(env_id, **kwargs)


def test_human_render_mode_is_the_envs_own():
    pytest.importorskip("pygame")
    env = gym.make("quadenv/Hover-v0", render_mode="human")
    assert not isinstance(env, gym.wrappers.HumanRendering)
    assert env.unwrapped.render_mode == "human"
