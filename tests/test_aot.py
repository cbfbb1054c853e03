"""The env step compiled at install (quadenv._aot) gives the JIT's numbers, and is used only where
it is built from the sources in place."""

from __future__ import annotations

import os
import types

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401  (registers the envs)
from quadenv import _aot
from quadenv.tasks.checkpoint import CheckpointTask
from quadenv.tasks.hover import HoverTask

pytest.importorskip("numba")

DISTURBANCES = {"wind_velocity": (0.5, 0.0, 0.0), "gust_std": 0.3, "motor_tau": 0.03,
                "mass_range": 0.1, "inertia_range": 0.1}  # fmt: skip
# every branch of the kernel: each action mode, both tasks and integrators, the last action in the
# observation, wind, gusts, a motor lag, randomised vehicles, out-of-range actions, episode ends
CASES = [
    ("quadenv/Hover-v0", {"action_mode": "rotor_speeds"}),
    ("quadenv/Hover-v0", {"action_mode": "thrust_torque", "disturbances": DISTURBANCES}),
    ("quadenv/Hover-v0", {"action_mode": "thrust_rates", "substeps": 3, "disturbances": DISTURBANCES}),
    ("quadenv/Hover-v0", {"integrator": "euler", "include_last_action": True}),
    ("quadenv/Checkpoint-v0", {"action_mode": "thrust_torque", "disturbances": DISTURBANCES}),
    ("quadenv/Checkpoint-v0", {"action_mode": "thrust_rates"}),
]


@pytest.fixture
def built():
    """The ahead-of-time kernel, built and up to date; CI must have it (setup.py builds it)."""
    from quadenv import _jit

    if not _jit.ENABLED:
        pytest.skip("interpreted run: nothing compiled")
    kernel = _aot.kernel(HoverTask)
    if kernel is None:
        if os.environ.get("CI", "").lower() == "true" and "QUADENV_DISABLE_AOT" not in os.environ:
            pytest.fail(f"CI installs quadenv with its ahead-of-time kernel, but it is {_aot.status()}")
        pytest.skip(f"ahead-of-time kernel {_aot.status()} (reinstall: pip install -e .)")
    return kernel


@pytest.fixture
def reload(monkeypatch):
    """Look for the extension module again, with what the test patched."""
    monkeypatch.setattr(_aot, "_loaded", None)  # the cached answer comes back afterwards


def rollout(env_id, kwargs, expected_kernel):
    env = gym.make(env_id, max_episode_steps=40, **kwargs)
    assert env.unwrapped._batch._serial is expected_kernel
    rng = np.random.default_rng(3)
    obs, info = env.reset(seed=11)
    out = [obs.astype(np.float64), info["state"]]
    for _ in range(120):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1.3, 1.3, 4))
        out += [obs.astype(np.float64), [reward, terminated, truncated], info["state"],
                info["rotor_speeds"], list(info["reward_terms"].values())]  # fmt: skip
        if terminated or truncated:
            obs, info = env.reset()
            out += [obs.astype(np.float64), info["state"]]
    assert env.unwrapped._batch._serial is expected_kernel
    return np.concatenate([np.ravel(np.asarray(x, dtype=np.float64)) for x in out])


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_single_env_steps_alike_compiled_ahead_of_time_and_by_the_jit(built, reload, env_id, kwargs):
    task = HoverTask if "Hover" in env_id else CheckpointTask
    ahead = rollout(env_id, kwargs, _aot.kernel(task))
    assert _aot.kernel(task) is not None
    _aot._loaded = (None, "off: this test")
    jit = rollout(env_id, kwargs, task.kernels().step_blocks)
    np.testing.assert_allclose(ahead, jit, rtol=1e-12, atol=1e-12)


def test_signature_is_the_types_a_batch_binds():
    numba = pytest.importorskip("numba")
    from numba.core import sigutils

    args, ret = sigutils.normalize_signature(_aot.SIGNATURE)
    for env_id in ("quadenv/Hover-v0", "quadenv/Checkpoint-v0"):
        batch = gym.make(env_id).unwrapped._batch
        assert tuple(numba.typeof(a) for a in batch._args) == tuple(args)
    assert ret == numba.int64


def serial_kernel(num_envs=None):
    if num_envs is None:
        return gym.make("quadenv/Hover-v0").unwrapped._batch._serial
    return gym.make_vec("quadenv/Hover-v0", num_envs=num_envs).unwrapped._batch._serial


def test_only_a_batch_of_one_steps_ahead_of_time(built):
    assert serial_kernel() is built
    assert serial_kernel(1) is built
    assert serial_kernel(2) is HoverTask.kernels().step_blocks


def test_a_stale_build_is_not_used(reload, monkeypatch):
    fake = types.ModuleType("quadenv._step_aot")
    fake.step_blocks_HoverTask = HoverTask.kernels().step_blocks  # a stand-in: only its digest is read
    fake.source_digest = lambda: _aot.source_digest() ^ 1  # built from other sources
    monkeypatch.setitem(__import__("sys").modules, "quadenv._step_aot", fake)
    monkeypatch.delenv("QUADENV_DISABLE_AOT", raising=False)
    assert _aot.kernel(HoverTask) is None
    assert _aot.status().startswith("stale")
    _aot._loaded = None
    fake.source_digest = _aot.source_digest  # built from these sources
    assert _aot.kernel(HoverTask) is fake.step_blocks_HoverTask

    class Elsewhere(HoverTask):  # a task quadenv does not ship has no kernel built at install
        pass

    assert _aot.kernel(Elsewhere) is None


def test_disabled_by_the_environment(built, reload, monkeypatch):
    monkeypatch.setenv("QUADENV_DISABLE_AOT", "1")
    assert _aot.kernel(HoverTask) is None
    assert serial_kernel() is HoverTask.kernels().step_blocks
    assert "QUADENV_DISABLE_AOT" in _aot.status()


def test_source_digest_follows_every_source_path_and_byte(tmp_path, monkeypatch):
    (tmp_path / "envs").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "envs" / "b.py").write_text("y = 2\n")
    (tmp_path / "notes.txt").write_text("not a source\n")
    monkeypatch.setattr(_aot, "_PACKAGE", tmp_path)
    digests = [_aot.source_digest()]
    (tmp_path / "notes.txt").write_text("still not a source\n")
    assert _aot.source_digest() == digests[0]
    (tmp_path / "envs" / "b.py").write_text("y = 3\n")
    digests.append(_aot.source_digest())
    (tmp_path / "envs" / "b.py").rename(tmp_path / "envs" / "c.py")
    digests.append(_aot.source_digest())
    (tmp_path / "d.py").write_text("")
    digests.append(_aot.source_digest())
    assert len(set(digests)) == len(digests)
