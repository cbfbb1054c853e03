"""The env step compiled at install (quadenv._aot) gives the JIT's numbers, and is used only where
it is built from the sources in place."""

from __future__ import annotations

import os
import types

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401  (registers the envs)
from quadenv import _aot, _jit
from quadenv.envs.batch import installed_kernel, task_kernels
from quadenv.tasks.checkpoint import CheckpointTask
from quadenv.tasks.hover import HoverTask
from quadenv.tasks.track import TrackTask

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
    ("quadenv/Track-v0", {"disturbances": {**DISTURBANCES, "observation_noise_std": 0.01}}),
]
TASKS = {"quadenv/Hover-v0": HoverTask, "quadenv/Checkpoint-v0": CheckpointTask,
         "quadenv/Track-v0": TrackTask}  # fmt: skip


@pytest.fixture
def built():
    """The ahead-of-time kernel, built and up to date; CI must have it (setup.py builds it)."""
    if not _jit.ENABLED:
        pytest.skip("interpreted run: nothing compiled")
    kernel = installed_kernel(HoverTask)
    if kernel is None:
        status = _jit.aot_status()
        if os.environ.get("CI", "").lower() == "true" and "QUADENV_DISABLE_AOT" not in os.environ:
            pytest.fail(f"CI installs quadenv with its ahead-of-time kernel, but it is {status}")
        pytest.skip(f"ahead-of-time kernel {status} (reinstall: pip install -e .)")
    return kernel


@pytest.fixture
def reload(monkeypatch):
    """Look for the extension module again, with what the test patched."""
    monkeypatch.setattr(_jit, "_aot_loaded", None)  # the cached answer comes back afterwards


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
    task = TASKS[env_id]
    ahead = rollout(env_id, kwargs, installed_kernel(task))
    assert installed_kernel(task) is not None
    _jit._aot_loaded = (None, "off: this test")
    jit = rollout(env_id, kwargs, task_kernels(task).step_blocks)
    np.testing.assert_allclose(ahead, jit, rtol=1e-12, atol=1e-12)


def test_signature_is_the_types_a_batch_binds():
    numba = pytest.importorskip("numba")
    from numba.core import sigutils

    args, ret = sigutils.normalize_signature(_aot.SIGNATURE)
    for env_id in TASKS:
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
    assert serial_kernel(2) is task_kernels(HoverTask).step_blocks


def test_a_stale_build_is_not_used(reload, monkeypatch):
    fake = types.ModuleType("quadenv._step_aot")
    # a stand-in: only its digest is read
    fake.step_blocks_HoverTask = task_kernels(HoverTask).step_blocks
    fake.source_digest = lambda: _jit.source_digest() ^ 1  # built from other sources
    monkeypatch.setitem(__import__("sys").modules, "quadenv._step_aot", fake)
    monkeypatch.delenv("QUADENV_DISABLE_AOT", raising=False)
    assert installed_kernel(HoverTask) is None
    assert _jit.aot_status().startswith("stale")
    _jit._aot_loaded = None
    fake.source_digest = _jit.source_digest  # built from these sources
    assert installed_kernel(HoverTask) is fake.step_blocks_HoverTask

    class HoverTask2(HoverTask):  # a task quadenv does not ship has no kernel built at install
        pass

    HoverTask2.__name__ = "HoverTask"  # not even one of a shipped task's name
    HoverTask2.__module__ = __name__
    assert installed_kernel(HoverTask2) is None


def test_disabled_by_the_environment(built, reload, monkeypatch):
    monkeypatch.setenv("QUADENV_DISABLE_AOT", "1")
    assert installed_kernel(HoverTask) is None
    assert serial_kernel() is task_kernels(HoverTask).step_blocks
    assert "QUADENV_DISABLE_AOT" in _jit.aot_status()


def test_source_digest_follows_every_source_path_and_byte(tmp_path):
    (tmp_path / "envs").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "envs" / "b.py").write_text("y = 2\n")
    (tmp_path / "notes.txt").write_text("not a source\n")
    digests = [_jit.source_digest(str(tmp_path))]
    (tmp_path / "notes.txt").write_text("still not a source\n")
    assert _jit.source_digest(str(tmp_path)) == digests[0]
    (tmp_path / "envs" / "b.py").write_text("y = 3\n")
    digests.append(_jit.source_digest(str(tmp_path)))
    (tmp_path / "envs" / "b.py").rename(tmp_path / "envs" / "c.py")
    digests.append(_jit.source_digest(str(tmp_path)))
    (tmp_path / "d.py").write_text("")
    digests.append(_jit.source_digest(str(tmp_path)))
    assert len(set(digests)) == len(digests)


# ------------------------------------------------------------------------------------------------
# The build cache: what an install of sources built before copies instead of compiling


def _built_files(folder, text):
    """A stand-in for a build's outputs: an extension module file and a vector steps' folder."""
    folder.mkdir(parents=True, exist_ok=True)
    module = folder / "_step_aot.cpython-311-x86_64-linux-gnu.so"
    module.write_bytes(text.encode() * 100)
    kernels = folder / "_kernels"
    kernels.mkdir(exist_ok=True)
    (kernels / "step.nbi").write_text(text)
    (kernels / "step.1.nbc").write_text(text * 2)
    return str(module), str(kernels)


def test_the_build_cache_gives_back_what_a_build_kept(tmp_path):
    cache = _aot.BuildCache(tmp_path / "cache", "key")
    module, kernels = _built_files(tmp_path / "build", "compiled")
    cache.save(module, kernels)
    target = tmp_path / "install"
    target.mkdir()
    into = str(target / os.path.basename(module))
    assert cache.restore_module(into)
    assert cache.restore_kernels(str(target / "_kernels"))
    assert open(into, "rb").read() == open(module, "rb").read()
    assert sorted(os.listdir(target / "_kernels")) == ["step.1.nbc", "step.nbi"]
    assert (target / "_kernels" / "step.1.nbc").read_text() == "compiledcompiled"


def test_an_entry_without_the_vector_steps_restores_the_module_only(tmp_path):
    cache = _aot.BuildCache(tmp_path / "cache", "key")
    module, _ = _built_files(tmp_path / "build", "editable")
    cache.save(module, None)  # an editable build compiles no vector steps
    assert cache.restore_module(str(tmp_path / os.path.basename(module)))
    assert not cache.restore_kernels(str(tmp_path / "_kernels"))
    assert not (tmp_path / "_kernels").exists()
    # a later wheel build adds them; an editable build after it keeps them
    module, kernels = _built_files(tmp_path / "build2", "wheel")
    cache.save(module, kernels)
    cache.save(module, None)
    assert cache.restore_kernels(str(tmp_path / "_kernels"))


def test_an_empty_cache_restores_nothing(tmp_path):
    cache = _aot.BuildCache(tmp_path / "cache", "key")
    assert not cache.restore_module(str(tmp_path / "_step_aot.so"))
    assert not cache.restore_kernels(str(tmp_path / "_kernels"))
    assert not (tmp_path / "_step_aot.so").exists()


def test_the_build_cache_keeps_the_newest_entries_only(tmp_path):
    folder = tmp_path / "cache"
    for n in range(_aot.BUILD_CACHE_KEEP + 2):
        module, kernels = _built_files(tmp_path / f"build{n}", f"build {n}")
        _aot.BuildCache(folder, f"key{n}").save(module, kernels)
        os.utime(folder / f"key{n}", (1e9 + n, 1e9 + n))  # one second apart
    kept = sorted(p.name for p in folder.iterdir())
    assert len(kept) == _aot.BUILD_CACHE_KEEP
    assert "key0" not in kept and "key1" not in kept
    module, kernels = _built_files(tmp_path / "last", "last")
    _aot.BuildCache(folder, "key-last").save(module, kernels)
    assert "key-last" in os.listdir(folder) and "key2" not in os.listdir(folder)


def test_an_unwritable_build_cache_is_a_build_like_any_other(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    cache = _aot.BuildCache(blocker / "cache", "key")  # its folder cannot be made
    module, kernels = _built_files(tmp_path / "build", "x")
    cache.save(module, kernels)  # no error
    assert not cache.restore_module(str(tmp_path / "copy.so"))


def test_the_build_cache_s_folder_and_off_switch(tmp_path, monkeypatch):
    setup = tmp_path / "setup.py"
    setup.write_text("setup()\n")
    monkeypatch.setenv(_aot.BUILD_CACHE_ENV, str(tmp_path / "mine"))
    assert _aot.BuildCache.for_build(str(setup)).folder == tmp_path / "mine"
    for off in ("off", "0", "OFF", ""):
        monkeypatch.setenv(_aot.BUILD_CACHE_ENV, off)
        assert _aot.BuildCache.for_build(str(setup)) is None
    monkeypatch.delenv(_aot.BUILD_CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _aot.BuildCache.for_build(str(setup)).folder == tmp_path / "xdg" / "quadenv" / "build"


def test_the_build_key_follows_the_sources_the_build_script_and_the_compiler(monkeypatch):
    key = _aot.build_key(b"setup()\n")
    assert key == _aot.build_key(b"setup()\n")
    assert _aot.build_key(b"setup(ext_modules=[])\n") != key
    monkeypatch.setenv("NUMBA_CPU_NAME", "generic")  # numba told to compile for another CPU
    assert _aot.build_key(b"setup()\n") != key
    monkeypatch.delenv("NUMBA_CPU_NAME")
    monkeypatch.setattr(_aot, "source_digest", lambda: 12345)  # other sources of the package
    assert _aot.build_key(b"setup()\n") != key
