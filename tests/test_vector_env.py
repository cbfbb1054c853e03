"""The native vector env: equal to N single envs, autoreset modes, seeding, info layout."""

from __future__ import annotations

import os
import weakref

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import quadenv  # noqa: F401
from quadenv.envs import CheckpointVectorEnv, HoverVectorEnv

N = 5


def actions(rng, n):
    # wide enough that some episodes crash, so termination and autoreset are exercised
    return rng.uniform(-0.6, 0.6, (n, 4)).astype(np.float32)


@pytest.mark.parametrize("env_id", ["quadenv/Hover-v0", "quadenv/Checkpoint-v0"])
@pytest.mark.parametrize("mode", ["thrust_torque", "thrust_rates", "rotor_speeds"])
def test_vector_env_equals_single_envs_step_for_step(env_id, mode):
    disturbances = {"gust_std": 0.3, "mass_range": 0.1, "observation_noise_std": 0.01}
    kwargs = {"action_mode": mode, "max_episode_steps": 40, "disturbances": disturbances}
    if env_id.endswith("Checkpoint-v0"):
        kwargs["layout"] = "random"
    venv = gym.make_vec(env_id, num_envs=N, **kwargs)
    assert isinstance(venv.unwrapped, (HoverVectorEnv, CheckpointVectorEnv))
    singles = [gym.make(env_id, **kwargs) for _ in range(N)]
    seed = 11
    vobs, _ = venv.reset(seed=seed)
    sobs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.array(sobs))
    rng = np.random.default_rng(0)
    pending = [False] * N  # a single env whose episode ended is reset at the next step
    episodes_ended = 0
    for _ in range(120):
        act = actions(rng, N)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(act)
        for i, env in enumerate(singles):
            if pending[i]:
                obs, _ = env.reset()
                rew, term, trunc, state = 0.0, False, False, env.unwrapped.state
                pending[i] = False
            else:
                obs, rew, term, trunc, info = env.step(act[i])
                state = info["state"]
                pending[i] = term or trunc
                episodes_ended += term or trunc
            np.testing.assert_array_equal(vobs[i], obs)
            assert vrew[i] == rew and vterm[i] == term and vtrunc[i] == trunc
            np.testing.assert_array_equal(vinfo["state"][i], state)
    assert episodes_ended >= N  # autoreset really happened


def test_same_step_autoreset_reports_final_observation():
    kwargs = {"max_episode_steps": 10}
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=3, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    single = gym.make("quadenv/Hover-v0", **kwargs)
    venv.reset(seed=0)
    single.reset(seed=0)
    act = np.zeros((3, 4), dtype=np.float32)
    for _t in range(10):
        obs, _, term, trunc, info = venv.step(act)
        sobs, _, _, strunc, _ = single.step(act[0])
    assert trunc.all() and not term.any() and strunc
    assert info["_final_obs"].all()
    np.testing.assert_array_equal(info["final_obs"][0], sobs)
    # the returned observation is already the next episode's first one
    np.testing.assert_array_equal(obs[0], single.reset()[0])
    # and the next step continues it, not the finished one
    obs, rew, term, trunc, _ = venv.step(act)
    assert not trunc.any() and rew[0] != 0.0


def two_envs_whose_episodes_just_ended():
    """A vector env of two whose episodes were truncated at the last step (3 steps each)."""
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2, max_episode_steps=3)
    venv.reset(seed=0)
    for _ in range(3):
        _, _, _, trunc, _ = venv.step(np.zeros((2, 4), dtype=np.float32))
    assert trunc.all()
    return venv


def test_next_step_autoreset_ignores_the_action():
    venv = two_envs_whose_episodes_just_ended()
    obs, rew, term, trunc, _ = venv.step(np.ones((2, 4), dtype=np.float32))
    assert (rew == 0).all() and not term.any() and not trunc.any()
    fresh = gym.make_vec("quadenv/Hover-v0", num_envs=2, max_episode_steps=3)
    # the reset continues each env's generator: same as a single env reset twice
    single = gym.make("quadenv/Hover-v0")
    single.reset(seed=1)
    np.testing.assert_array_equal(obs[1], single.reset()[0])
    assert fresh.num_envs == 2


@pytest.mark.parametrize("autoreset_mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_returned_arrays_belong_to_the_caller(autoreset_mode):
    # the vector env hands out its step's arrays without copying them: later steps, autoresets
    # and resets must never write into what an earlier call returned
    venv = gym.make_vec(
        "quadenv/Hover-v0", num_envs=4, max_episode_steps=3, autoreset_mode=autoreset_mode
    )
    obs0, info0 = venv.reset(seed=0)
    kept = [(obs0.copy(), info0["state"].copy())]
    returned = [(obs0, info0["state"])]
    rng = np.random.default_rng(0)
    for _ in range(7):  # through two autoresets
        obs, _, _, _, info = venv.step(rng.uniform(-1, 1, (4, 4)).astype(np.float32))
        returned.append((obs, info["state"]))
        kept.append((obs.copy(), info["state"].copy()))
    obs, info = venv.reset(options={"reset_mask": np.array([True, False, True, False])})
    for (obs_r, state_r), (obs_k, state_k) in zip(returned, kept):
        np.testing.assert_array_equal(obs_r, obs_k)
        np.testing.assert_array_equal(state_r, state_k)
    # the info of a step reports the state its observation shows
    np.testing.assert_array_equal(info["_state"], [True, False, True, False])
    np.testing.assert_allclose(obs[:, 3:6], info["state"][:, 6:9], rtol=1e-6)


def test_arrays_the_caller_dropped_are_written_again_and_held_ones_never():
    # the vector env writes a step's arrays again once nothing outside it refers to them: a
    # view, a reward row or a nested info dict the caller keeps must keep the array its own
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=4)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)

    def step():
        return venv.step(rng.uniform(-0.3, 0.3, (4, 4)).astype(np.float32))

    def arrays(result):  # weak references to the arrays behind a step's results
        obs, reward, _, _, info = result
        return [weakref.ref(a) for a in (obs, info["state"].base, reward.base)]

    def same(refs, result):
        return all(r() is a() for r, a in zip(refs, arrays(result)))

    first = arrays(step())
    assert same(first, step())  # the first step's results were dropped: written again
    # a loop that keeps each step's results until the next returns: two sets take turns
    results = step()
    held_during_next = arrays(results)
    results = step()  # a new set: the last was still held during the call
    second = arrays(results)
    assert not any(r() is a() for r, a in zip(held_during_next, second))
    results = step()  # the set before, let go of by now, while the second is held
    assert same(held_during_next, results)
    results = step()
    assert same(second, results)
    del results
    obs, reward, _, _, info = step()
    # each kind of reference on its own keeps its array
    held = {
        "obs row": obs[1],
        "reward": reward,
        "alive term": info["reward_terms"]["alive"],
        "state rows": info["state"][2:],
    }
    del obs, reward, info, _
    kept = {name: value.copy() for name, value in held.items()}
    for _ in range(2):
        step()
    for _ in range(3):  # a loop that keeps each step's results: the spare sets take turns
        results = step()
    del results
    for name, value in held.items():
        np.testing.assert_array_equal(value, kept[name], err_msg=name)


def test_without_exact_reference_counts_every_array_is_new(monkeypatch):
    # where reference counts are not exact (not CPython, or no GIL) nothing is written again
    monkeypatch.setattr("quadenv.envs.batch._EXACT_REFCOUNTS", False)
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2, action_mode="rotor_speeds")
    venv.reset(seed=0, options={"state": np.array([[0.0, 0, 1] + [0] * 9, [0.0, 0, 1.5] + [0] * 9])})
    rotors_off = -np.ones((2, 4), dtype=np.float32)
    handed_out, reasons = [], 0
    for _ in range(110):  # both envs hit the floor, at different steps
        obs, reward, _, _, info = venv.step(rotors_off)
        arrays = [obs, reward.base, info["state"].base]
        if "termination_reason" in info:
            arrays.append(info["termination_reason"])
            reasons += 1
        assert not any(ref() is array for ref in handed_out for array in arrays)
        handed_out += [weakref.ref(array) for array in arrays]
        del obs, reward, info, arrays, _
    assert reasons == 2


def test_partial_reset_keeps_the_other_envs_observations_whichever_arrays_it_writes():
    # a partial reset's observations of the envs not reset are their last ones, also when the
    # reset writes a set of arrays set aside earlier (the last step's still held)
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=3)
    venv.reset(seed=0)
    action = np.zeros((3, 4), dtype=np.float32)
    results = venv.step(action)
    results = venv.step(action)  # the first set is set aside, and free once this returns
    obs, _ = venv.reset(options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_array_equal(obs[1:], results[0][1:])
    assert not np.array_equal(obs[0], results[0][0])


@pytest.mark.parametrize("keep", [False, True])
def test_termination_reasons_are_each_steps_own(keep):
    # two envs fall from different heights and end at different steps; the reasons array of the
    # second is written again (keep=False) or new (keep=True) and names only the second env
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2, action_mode="rotor_speeds")
    start = np.zeros((2, 12))
    start[:, 2] = (1.0, 1.5)
    venv.reset(seed=0, options={"state": start})
    rotors_off = -np.ones((2, 4), dtype=np.float32)
    ended, held = [], []
    for _ in range(300):
        _, _, terminated, _, info = venv.step(rotors_off)
        if terminated.any():
            ended.append(info["termination_reason"].tolist())
            if keep:
                held.append((info["termination_reason"], ended[-1]))
        del info
        if len(ended) == 2:
            break
    assert ended == [["out_of_bounds", None], [None, "out_of_bounds"]]
    for reasons, names in held:
        assert reasons.tolist() == names


def test_seeds_and_reset_mask():
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=3)
    a, _ = venv.reset(seed=[5, 6, 7])
    b, _ = venv.reset(seed=5)
    np.testing.assert_array_equal(a, b)
    c, _ = venv.reset(seed=5)
    np.testing.assert_array_equal(b, c)
    venv.step(np.zeros((3, 4), dtype=np.float32))
    moved = venv.unwrapped.state
    mask = np.array([True, False, False])
    d, info = venv.reset(seed=5, options={"reset_mask": mask})
    np.testing.assert_array_equal(d[0], a[0])
    np.testing.assert_array_equal(venv.unwrapped.state[1:], moved[1:])
    assert info["_state"].tolist() == [True, False, False]
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2])


def test_batched_reset_options():
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2)
    states = np.zeros((2, 12))
    states[1, 0] = 0.5
    _, info = venv.reset(seed=0, options={"state": states, "target": (0.0, 0.0, 0.0)})
    np.testing.assert_array_equal(info["state"], states)
    with pytest.raises(ValueError, match="rows"):
        venv.reset(options={"state": np.zeros((3, 12))})


def test_vector_info_layout_and_termination_reason():
    venv = gym.make_vec("quadenv/Checkpoint-v0", num_envs=2, action_mode="rotor_speeds")
    venv.reset(seed=0)
    off = -np.ones((2, 4), dtype=np.float32)
    for _ in range(200):
        _, _, term, _, info = venv.step(off)
        if term.any():
            break
    assert term.all()
    assert info["termination_reason"].tolist() == ["out_of_bounds", "out_of_bounds"]
    assert info["_termination_reason"].all()
    assert set(info["reward_terms"]) >= {"alive", "crash", "_crash"}
    assert info["is_success"].dtype == np.bool_ and not info["is_success"].any()


@pytest.mark.parametrize("num_envs", [1, 2, 300])  # the compiled-at-install, serial, threaded kernels
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_bad_vector_actions_raise_and_change_nothing(num_envs, dtype, bad):
    venv, twin = (gym.make_vec("quadenv/Hover-v0", num_envs=num_envs) for _ in range(2))
    for env in (venv, twin):
        env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros(4, dtype=dtype))
    actions = np.full((num_envs, 4), 0.1, dtype=dtype)
    actions[num_envs - 1, 2] = bad
    with pytest.raises(ValueError, match="finite"):
        venv.step(actions)
    actions[num_envs - 1, 2] = 0.1
    np.testing.assert_array_equal(venv.step(actions)[0], twin.step(actions)[0])


def unaligned(a: np.ndarray) -> np.ndarray:
    """A writeable C-contiguous copy of ``a`` at an address that is not a multiple of its item size."""
    raw = np.zeros(a.nbytes + 1, dtype=np.uint8)
    out = raw[1:].view(a.dtype).reshape(a.shape)
    out[...] = a
    assert not out.flags.aligned and out.flags.c_contiguous and out.flags.writeable
    return out


@pytest.mark.parametrize("num_envs", [1, 2, 300])
def test_actions_of_any_layout_and_float_type_step_alike(num_envs):
    # float32 C arrays and float64 ones are read in place, the others converted: the same numbers
    rng = np.random.default_rng(2)
    values = rng.uniform(-1.2, 1.2, (8, num_envs, 4)).astype(np.float32)  # some clipped
    variants = {
        "float32": lambda a: a,
        "float64": lambda a: a.astype(np.float64),
        "fortran": lambda a: np.asfortranarray(a),
        "strided": lambda a: np.repeat(a, 2, axis=1)[:, ::2],
        "read-only": lambda a: np.frombuffer(a.tobytes(), np.float32).reshape(a.shape),
        "unaligned": lambda a: unaligned(a),
        "float16": lambda a: a.astype(np.float16).astype(np.float32),
        "list": lambda a: a.tolist(),
    }
    results = {}
    for name, convert in variants.items():
        venv = gym.make_vec("quadenv/Hover-v0", num_envs=num_envs, max_episode_steps=3)
        obs, _ = venv.reset(seed=1)
        rows = [obs.copy()]
        for a in values:
            obs, reward, *_ = venv.step(convert(a))
            rows += [obs.copy(), reward.astype(np.float32)[:, None]]
        results[name] = np.concatenate(rows, axis=1)
    f16 = results.pop("float16")
    for name, value in results.items():
        np.testing.assert_array_equal(value, results["float32"], err_msg=name)
    assert not np.array_equal(f16, results["float32"])  # the comparison sees the actions


def test_large_batch_runs_in_parallel_and_matches_small_batches():
    """The threaded kernel gives the same numbers as the serial one (envs are independent)."""
    big = gym.make_vec("quadenv/Hover-v0", num_envs=300, num_threads=3)
    serial = gym.make_vec("quadenv/Hover-v0", num_envs=300, num_threads=1)
    small = gym.make_vec("quadenv/Hover-v0", num_envs=3)
    assert big.unwrapped._batch.threads == 3 and serial.unwrapped._batch.threads == 1
    obs_big, _ = big.reset(seed=0)
    serial.reset(seed=0)
    obs_small, _ = small.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(20):
        act = actions(rng, 300)
        obs_big, rew_big, *_, info_big = big.step(act)
        obs_serial, rew_serial, *_, info_serial = serial.step(act)
        obs_small, *_ = small.step(act[:3])
    np.testing.assert_array_equal(obs_big, obs_serial)
    np.testing.assert_array_equal(rew_big, rew_serial)
    np.testing.assert_array_equal(info_big["state"], info_serial["state"])
    np.testing.assert_array_equal(obs_big[:3], obs_small)


def _step_in_child(queue):
    venv = HoverVectorEnv(300, max_episode_steps=50)
    venv.reset(seed=0)
    for _ in range(3):
        obs, *_ = venv.step(np.zeros((300, 4), dtype=np.float32))
    queue.put(obs)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_of_a_parallel_process_still_steps():
    """GNU OpenMP cannot start parallel regions in a child forked after the parent ran one: the
    child must fall back to one thread (quadenv._threads), not die."""
    import multiprocessing

    parent = HoverVectorEnv(300, max_episode_steps=50)
    parent.reset(seed=0)
    for _ in range(3):
        expected, *_ = parent.step(np.zeros((300, 4), dtype=np.float32))
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_step_in_child, args=(queue,))
    child.start()
    child.join(120)
    assert child.exitcode == 0, f"the forked child ended with {child.exitcode}"
    np.testing.assert_array_equal(queue.get(timeout=10), expected)


def test_parallel_autoresets_equal_the_serial_kernel():
    """Every env ends its episode at every other step: the threaded kernel lists the same envs
    as ended, in both halves of the batch and in order, draws the same starts from each env's
    generator, and leaves the same generator states as the serial one."""
    n = 300
    envs = [gym.make_vec("quadenv/Hover-v0", num_envs=n, max_episode_steps=1, num_threads=t)
            for t in (2, 1)]  # fmt: skip
    assert [env.unwrapped._batch.threads for env in envs] == [2, 1]
    for env in envs:
        env.reset(seed=5)
    act = np.zeros((n, 4), dtype=np.float32)
    for step in range(12):
        (obs_a, rew_a, term_a, trunc_a, _), (obs_b, rew_b, term_b, trunc_b, _) = (
            env.step(act) for env in envs
        )
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        assert trunc_a.all() == (step % 2 == 0) and (trunc_a == trunc_b).all()
        assert not term_a.any() and not term_b.any()
        if step % 2 == 0:
            ended = [env.unwrapped._batch.ended(n) for env in envs]
            np.testing.assert_array_equal(ended[0][0], np.arange(n))
            np.testing.assert_array_equal(ended[1][0], np.arange(n))
    rows = [env.unwrapped._batch.draws for env in envs]  # the generators' states
    np.testing.assert_array_equal(rows[0], rows[1])


def test_a_partial_reset_keeps_the_pending_autoresets_of_the_other_envs():
    venv = two_envs_whose_episodes_just_ended()  # each starts a new episode at its next step
    act = np.zeros((2, 4), dtype=np.float32)
    venv.reset(options={"reset_mask": np.array([True, False])})
    obs, rew, term, trunc, info = venv.step(act)
    # env 1 still autoresets (reward 0, its state the new start); env 0 steps its new episode
    assert rew[1] == 0.0 and rew[0] != 0.0 and not trunc.any()
    np.testing.assert_array_equal(info["state"][1], venv.unwrapped.state[1])
    _, _, _, trunc, _ = venv.step(act)
    _, _, _, trunc, _ = venv.step(act)
    assert trunc[0] and not trunc[1]  # env 0's episode began at the reset, env 1's a step later


def test_one_vehicle_for_all_envs_steps_as_per_env_vehicles():
    """Without domain randomisation the kernel reads the batch's one vehicle instead of each
    env's row of parameters: the same numbers, bit for bit (motor lag on, so the lag rows count)."""
    from quadenv.sim import rows

    kwargs = {"num_envs": 70, "max_episode_steps": 30, "disturbances": {"motor_tau": 0.02}}
    shared, per_env = (gym.make_vec("quadenv/Hover-v0", **kwargs) for _ in range(2))
    assert shared.unwrapped._batch.iconf[rows.ICONF.vehicles] == 0
    per_env.unwrapped._batch.iconf[rows.ICONF.vehicles] = 1
    shared.reset(seed=2)
    per_env.reset(seed=2)
    rng = np.random.default_rng(3)
    for _ in range(40):
        act = actions(rng, 70)
        a, b = shared.step(act), per_env.step(act)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[4]["rotor_speeds"], b[4]["rotor_speeds"])


def test_float_c_arrays_are_read_in_place_and_others_copied():
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2)
    venv.reset(seed=0)
    batch = venv.unwrapped._batch
    for dtype in (np.float32, np.float64):
        venv.step(np.full((2, 4), 0.25, dtype=dtype))
        assert not batch.action.any()  # the kernel read the caller's array
    venv.step(np.asfortranarray(np.full((2, 4), 0.25, dtype=np.float32)))
    assert (batch.action == 0.25).all()  # converted into the batch's own


def test_a_constant_wind_is_reported_from_the_first_reset():
    wind = {"wind_velocity": (1.0, 0.0, -0.5)}
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2, disturbances=wind)
    single = gym.make("quadenv/Hover-v0", disturbances=wind)
    params = venv.unwrapped.params
    expected = [params.Ax * 1.0, 0.0, params.Az * -0.5]  # the drag of Eq. 21 on the still vehicle
    _, vinfo = venv.reset(seed=0)
    _, info = single.reset(seed=0)
    np.testing.assert_allclose(vinfo["wind_force"], [expected, expected], rtol=1e-15)
    np.testing.assert_allclose(info["wind_force"], expected, rtol=1e-15)
    *_, vinfo = venv.step(np.zeros((2, 4), dtype=np.float32))
    np.testing.assert_allclose(vinfo["wind_force"], [expected, expected], rtol=1e-15)


def test_parallel_terminations_are_reported_as_the_serial_kernel_reports_them():
    # crashes in both halves of the batch: the threaded kernel's list of ended envs and their
    # codes, gathered from the threads, gives the reasons the serial one gives
    n = 300
    envs = [gym.make_vec("quadenv/Hover-v0", num_envs=n, num_threads=t) for t in (2, 1)]
    for env in envs:
        env.reset(seed=8)
    rng = np.random.default_rng(4)
    crashes = np.zeros(2, dtype=int)  # in each half of the batch
    for _ in range(60):
        act = rng.uniform(-1.0, 1.0, (n, 4)).astype(np.float32)
        (_, _, term_a, _, info_a), (_, _, term_b, _, info_b) = (env.step(act) for env in envs)
        np.testing.assert_array_equal(term_a, term_b)
        if term_a.any():
            np.testing.assert_array_equal(info_a["termination_reason"], info_b["termination_reason"])
            assert (info_a["termination_reason"][term_a] != None).all()  # noqa: E711
            crashes += [term_a[: n // 2].sum(), term_a[n // 2 :].sum()]
    assert (crashes > 0).all()
