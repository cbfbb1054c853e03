"""Evolution strategies after the RL run (quadenv.train.finetune): the estimator points downhill,
the population acts as each of its policies alone, a run lowers the score it is given and exports
its best evaluation, its episodes are seeded apart, and bad settings raise before anything trains."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from stable_baselines3 import PPO

from quadenv.config import from_mapping
from quadenv.train import benchmark, finetune
from quadenv.train.training import EVAL_SEED, TrainConfig, make_env, train

INTERFACE = {"action_mode": "thrust_rates", "include_last_action": True}


def config(**changes) -> TrainConfig:
    values = {
        "env_id": "quadenv/Hover-v0",
        "env_kwargs": dict(INTERFACE),
        "num_envs": 8,
        "timesteps": 512,
        "hyperparams": {"n_steps": 64, "batch_size": 256, "policy_kwargs": {"log_std_init": -4.5}},
        "finetune": {"iterations": 2, "pairs": 2, "episodes": 2, "eval_every": 1},
        "eval": {"freq": 0, "episodes": 4},
        "checkpoint_freq": 0,
        "progress_bar": False,
    }
    values.update(changes)
    return from_mapping(TrainConfig, values)


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    cfg = config()
    env = make_env(cfg, 4, 0, training=True)
    return PPO("MlpPolicy", env, seed=0, device="cpu", n_steps=64, batch_size=256,
               policy_kwargs={"net_arch": {"pi": [16, 16], "vf": [16]}})  # fmt: skip


# The estimator --------------------------------------------------------------------------------
def test_the_estimate_points_down_a_linear_score_and_depends_only_on_the_ranks():
    rng = np.random.default_rng(0)
    c = rng.standard_normal(50)
    theta, sigma, pairs = rng.standard_normal(50), 0.1, 400
    eps = rng.standard_normal((pairs, 50))
    members = np.concatenate([theta + sigma * eps, theta - sigma * eps])
    g = finetune.es_gradient(members @ c, eps, sigma)
    cosine = g @ -c / np.linalg.norm(g) / np.linalg.norm(c)
    assert cosine > 0.8  # the ascent of the fitness -score is the descent of the score
    same = finetune.es_gradient(np.exp(members @ c), eps, sigma)  # a monotone map of the scores
    np.testing.assert_array_equal(g, same)


def test_centred_ranks_span_minus_one_half_to_one_half_in_order():
    r = finetune.centred_ranks(np.array([3.0, -1.0, 2.0, 10.0]))
    np.testing.assert_allclose(r, [1 / 6, -0.5, -1 / 6, 0.5])


# The population -------------------------------------------------------------------------------
def test_a_population_of_one_acts_as_the_trained_model(model):
    theta = finetune.get_parameters(model.policy)
    population = finetune.Population(model.policy, theta, model.action_space)
    obs = np.random.default_rng(1).normal(size=(64, model.observation_space.shape[0]))
    expected, _ = model.predict(obs.astype(np.float32), deterministic=True)
    np.testing.assert_allclose(population.predict(obs)[0], expected, atol=1e-6)


def test_each_block_of_envs_is_flown_by_its_own_member(model):
    theta = finetune.get_parameters(model.policy)
    rng = np.random.default_rng(2)
    thetas = theta + 0.05 * rng.standard_normal((3, theta.size))
    obs = rng.normal(size=(3 * 5, model.observation_space.shape[0]))
    together = finetune.Population(model.policy, thetas, model.action_space).predict(obs)[0]
    for i in range(3):
        alone = finetune.Population(model.policy, thetas[i], model.action_space)
        np.testing.assert_allclose(together[5 * i : 5 * i + 5], alone.predict(obs[5 * i : 5 * i + 5])[0],
                                   atol=1e-6)  # fmt: skip


def test_parameters_written_back_are_what_the_model_then_flies(model):
    theta = finetune.get_parameters(model.policy)
    changed = theta + np.linspace(-0.01, 0.01, theta.size)
    try:
        finetune.set_parameters(model.policy, changed)
        np.testing.assert_allclose(finetune.get_parameters(model.policy), changed, atol=1e-7)
        obs = np.random.default_rng(3).normal(size=(16, model.observation_space.shape[0]))
        expected, _ = model.predict(obs.astype(np.float32), deterministic=True)
        population = finetune.Population(model.policy, changed, model.action_space)
        np.testing.assert_allclose(population.predict(obs)[0], expected, atol=1e-6)
        with pytest.raises(ValueError, match="entries"):
            finetune.set_parameters(model.policy, changed[:-1])
    finally:
        finetune.set_parameters(model.policy, theta)


# The scores ------------------------------------------------------------------------------------
def test_a_crashed_episode_scores_its_rms_error_plus_the_penalty(model):
    env = gym.make_vec("quadenv/Hover-v0", num_envs=4, **INTERFACE)
    theta = finetune.get_parameters(model.policy)
    population = finetune.Population(model.policy, theta, model.action_space)
    seeds = [50_000, 50_001, 50_002, 50_003]
    scores, metrics = finetune.episode_scores(env, population, seeds, crash_penalty=7.0)
    per = metrics["per_episode"]
    crashed = np.array([r not in ("success", "truncated") for r in per["termination_reason"]])
    assert crashed.any()  # an untrained policy crashes
    np.testing.assert_allclose(scores, np.asarray(per["rms_error"]) + 7.0 * crashed)


# A run ------------------------------------------------------------------------------------------
def test_evolution_lowers_the_score_of_a_linear_policy_and_exports_its_best(tmp_path):
    """A linear policy (no hidden layer) starts at zero weights, so the vehicle falls; ten
    iterations must lower the evaluation's RMS error, and the exported agent flies the evaluation
    episodes with the best evaluation's figures."""
    cfg = config(
        out=str(tmp_path),
        hyperparams={"n_steps": 64, "batch_size": 256, "learning_rate": 0.0,
                     "policy_kwargs": {"net_arch": {"pi": [], "vf": [16]}, "log_std_init": -4.5}},
        finetune={"iterations": 10, "pairs": 16, "episodes": 4, "sigma": 0.05, "learning_rate": 0.02,
                  "eval_every": 5},
    )  # fmt: skip
    torch.manual_seed(0)
    result = train(cfg)
    stats = result.summary["finetune"]
    evaluations = stats["evaluations"]
    assert [e["iteration"] for e in evaluations] == [0, 5, 10]
    first = evaluations[0]["rms_position_error_m"]
    best = min(evaluations, key=lambda e: tuple(e["headline_score"]))
    assert best["iteration"] == stats["best_iteration"] > 0
    assert best["rms_position_error_m"] < 0.9 * first
    assert stats["env_steps"] > 0 and len(stats["mean_score_per_iteration"]) == 10
    from quadenv.train.agents import load_agent

    agent = load_agent(result.run_dir / "agent")
    env = gym.make_vec("quadenv/Hover-v0", num_envs=cfg.eval.episodes, **INTERFACE)
    record = benchmark.run_batch(env, agent, EVAL_SEED)
    metrics = benchmark.episode_metrics(record, dt=env.dt, time_limit=env.max_episode_steps,
                                        radius=0.1, window=1.0)  # fmt: skip
    assert metrics["rms_error_mean"] == pytest.approx(best["rms_position_error_m"], rel=1e-4)


def test_the_scoring_episodes_are_seeded_apart_from_training_evaluation_and_benchmark():
    seeds = [finetune.episode_seeds(run, k, 64) for run in (0, 1, 127) for k in (1, 2, 1000)]
    flat = np.concatenate(seeds)
    assert flat.min() >= finetune.FINETUNE_SEED  # above the training envs, evaluation, benchmark
    assert np.unique(flat).size == flat.size  # no episode flown twice, across runs or iterations
    last = finetune.episode_seeds(0, finetune.SEEDS_PER_RUN // 64, 64)
    assert last.max() < finetune.episode_seeds(1, 1, 64).min()


def test_a_linear_learning_rate_decays_from_its_value_to_zero_over_the_iterations():
    fine = finetune.FinetuneConfig(iterations=4, learning_rate="lin_8e-4")
    assert [fine.step_size(k) for k in (1, 2, 3, 4)] == pytest.approx([8e-4, 6e-4, 4e-4, 2e-4])
    assert finetune.FinetuneConfig(iterations=4, learning_rate=5e-4).step_size(4) == 5e-4


# Bad settings --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "changes, match",
    [
        ({"finetune": {"iterations": -1}}, "finetune.iterations"),
        ({"finetune": {"iterations": 2, "pairs": 0}}, "finetune.pairs"),
        ({"finetune": {"iterations": 2, "episodes": 1.5}}, "finetune.episodes"),
        ({"finetune": {"iterations": 2, "sigma": 0.0}}, "finetune.sigma"),
        ({"finetune": {"iterations": 2, "learning_rate": -1e-3}}, "finetune.learning_rate"),
        ({"finetune": {"iterations": 2, "learning_rate": "lin_0"}}, "finetune.learning_rate"),
        ({"finetune": {"iterations": 2, "learning_rate": "cos_1e-3"}}, "finetune.learning_rate"),
        ({"finetune": {"iterations": 2, "crash_penalty": float("nan")}}, "finetune.crash_penalty"),
        ({"finetune": {"iterations": 2, "tilt_limit_deg": 95.0}}, "finetune.tilt_limit_deg"),
        ({"finetune": {"iterations": finetune.SEEDS_PER_RUN, "episodes": 2}}, "seeds of a run"),
        ({"algo": "sac", "hyperparams": {}}, "evolution strategies support algo ppo"),
        ({"normalize": {"obs": True}}, "normalize.obs: false"),
    ],
)
def test_bad_settings_raise_naming_them(changes, match):
    with pytest.raises(ValueError, match=match):
        config(**changes)
