"""The optimal-control bound: its model is the env's step, its flights replay through the env to
the RMS it stores, the cache answers only for the settings it was computed for, and no baseline
flies an episode below it.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401  (registers the environments)
from quadenv.baselines import optimal
from quadenv.sim.params import QuadParams
from quadenv.train import benchmark as bm

SEEDS = [100000 + i for i in range(100)]


def cached_suites() -> dict:
    return optimal.load_cache()["suites"]


def test_the_casadi_step_is_the_envs_step():
    ca = pytest.importorskip("casadi")
    rng = np.random.default_rng(0)
    for kwargs in ({}, {"substeps": 3}, {"integrator": "euler", "substeps": 2},
                   {"params": QuadParams(m=0.6)}, {"drag": False, "gyroscopic": False}):  # fmt: skip
        settings = optimal.bound_settings({"env_id": optimal.HOVER_ID, "kwargs": kwargs})
        step = optimal.step_function(settings)
        env = gym.make_vec(optimal.HOVER_ID, num_envs=16, action_mode="rotor_speeds", **kwargs)
        position = rng.uniform(-1, 1, (16, 3)) + np.array([0.0, 0.0, 1.0])
        angles = rng.uniform(-0.5, 0.5, (16, 3))
        states = np.concatenate([position, angles, rng.uniform(-1, 1, (16, 6))], axis=1)
        actions = rng.uniform(-1, 1, (16, 4))
        env.reset(options={"state": states})
        _, _, _, _, info = env.step(actions)
        ours = np.array([np.asarray(step(s, a)).ravel() for s, a in zip(states, actions)])
        np.testing.assert_allclose(ours, info["state"], rtol=1e-12, atol=1e-12)
        assert isinstance(step, ca.Function)


def test_which_suites_have_a_bound():
    suites = bm.default_suites()
    have = {name for name, suite in suites.items() if optimal.bound_settings(suite) is not None}
    assert have == {"hover", "hover_heavy", "hover_light"}
    # observation noise changes what a policy sees, not what the vehicle can do
    noisy = bm.SuiteConfig(bm.HOVER_ID, {"disturbances": {"observation_noise_std": 0.01}})
    assert optimal.bound_settings(noisy).digest() == optimal.bound_settings(suites["hover"]).digest()
    # the digest follows the physics and the episode, not the interface or the reward
    hover = optimal.bound_settings(suites["hover"]).digest()
    rates = bm.SuiteConfig(bm.HOVER_ID, {"action_mode": "thrust_rates"})
    assert optimal.bound_settings(rates).digest() == hover
    for kwargs, vehicle in (({"substeps": 2}, {}), ({"target": [0, 0, 2]}, {}), ({}, {"Az": 1.1})):
        assert optimal.bound_settings(bm.SuiteConfig(bm.HOVER_ID, kwargs, vehicle)).digest() != hover


def test_the_cache_holds_the_hover_suites():
    suites = cached_suites()
    for name in ("hover", "hover_heavy", "hover_light"):
        entry = suites[name]
        assert sorted(int(s) for s in entry["episodes"]) == SEEDS
        settings = optimal.bound_settings(bm.default_suites()[name])
        assert entry["model_digest"] == settings.digest()
        assert all(e["status"] == "Solve_Succeeded" for e in entry["episodes"].values())


@pytest.mark.parametrize("name", ["hover", "hover_heavy", "hover_light"])
def test_the_bounds_actions_replay_to_its_rms(name):
    entry = cached_suites()[name]
    settings = optimal.bound_settings(bm.default_suites()[name])
    assert entry["actions"]
    seeds = [int(s) for s in entry["actions"]]
    actions = np.array([entry["actions"][str(s)] for s in seeds])
    replayed = optimal.replay(settings, seeds, actions)
    for seed, rms in zip(seeds, replayed):
        episode = entry["episodes"][str(seed)]
        assert abs(rms - episode["rms"]) < 1e-9
        assert abs(rms - episode["rms_optimiser"]) < 1e-6  # the optimiser's model is the env's


def test_optimal_bound_answers_for_its_settings_only():
    suites = bm.default_suites()
    bound = optimal.optimal_bound(suites["hover"], SEEDS)
    cached = cached_suites()["hover"]["episodes"]
    np.testing.assert_array_equal(bound, [cached[str(s)]["rms"] for s in SEEDS])
    np.testing.assert_array_equal(optimal.optimal_bound("hover", SEEDS[:3]), bound[:3])
    assert optimal.optimal_bound(suites["hover_wind"], SEEDS) is None
    assert optimal.optimal_bound(suites["track"], SEEDS) is None
    assert optimal.optimal_bound(suites["hover"], [5]) is None  # not computed
    assert optimal.optimal_bound(bm.SuiteConfig(bm.HOVER_ID, {"dt": 0.02}), SEEDS) is None
    assert optimal.optimal_bound("no_such_suite", SEEDS) is None


def no_policy_below_the_bound(name: str, episodes: int) -> None:
    """Every baseline and the shipped hover agent fly each of the first ``episodes`` episodes of
    the suite ``name`` to its end with an RMS error at least the bound's."""
    pytest.importorskip("scipy")
    pytest.importorskip("osqp")
    from quadenv.train.policies import one_torch_thread, resolve_all, shipped_agent_names

    suite = bm.default_suites()[name]
    seeds = SEEDS[:episodes]
    config = bm.BenchmarkConfig(episodes=episodes, seed=seeds[0], plots=False)
    names = ["cascade", "tracker", "lqr", "mpc"]
    if "ppo-hover" in shipped_agent_names():
        pytest.importorskip("torch")
        names.append("ppo-hover")
    with one_torch_thread():  # as the benchmark runs agents
        results, _, _ = bm.run_suite(name, suite, resolve_all(names), config, log=lambda *_: None)
    bound = optimal.optimal_bound(suite, seeds)
    assert bound is not None
    for policy, metrics in results.items():
        per_episode = metrics["per_episode"]
        flown = np.array(per_episode["rms_error"])
        whole = np.array(per_episode["termination_reason"]) == "truncated"  # ran to the time limit
        assert whole.all(), policy
        assert np.all(flown >= bound), (policy, np.flatnonzero(flown < bound))


def test_no_policy_flies_below_the_bound():
    no_policy_below_the_bound("hover", 20)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hover", "hover_heavy", "hover_light"])
def test_no_policy_flies_below_the_bound_on_any_cached_episode(name):
    no_policy_below_the_bound(name, len(SEEDS))


def test_without_casadi_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)
    settings = optimal.bound_settings(bm.default_suites()["hover"])
    with pytest.raises(ModuleNotFoundError, match=r'pip install "quadenv\[optimal\]"'):
        optimal.Problem(settings)


@pytest.mark.slow
def test_a_fresh_solve_finds_the_cached_bound():
    pytest.importorskip("casadi")
    pytest.importorskip("scipy")
    settings = optimal.bound_settings(bm.default_suites()["hover"])
    problem = optimal.Problem(settings)
    start = optimal.start_states(settings, SEEDS[:1])[0]
    states, actions = optimal.lqr_flights(settings, SEEDS[:1])
    result = problem.solve(start, states[0], actions[0])
    cached = cached_suites()["hover"]["episodes"][str(SEEDS[0])]
    assert result["status"] == "Solve_Succeeded"
    assert abs(result["rms_optimiser"] - cached["rms_optimiser"]) < 1e-6
