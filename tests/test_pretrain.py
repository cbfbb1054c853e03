"""Behaviour cloning before PPO (quadenv.train.pretrain): the clone flies as its teacher, the
critic warm-up holds the actor, and bad settings raise before anything trains."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("scipy")

import torch
from stable_baselines3 import PPO

from quadenv.baselines import LQRPolicy
from quadenv.train import pretrain
from quadenv.train.training import TrainConfig, make_env, train

INTERFACE = {"action_mode": "thrust_rates", "include_last_action": True}


def config(**changes) -> TrainConfig:
    values = {
        "env_id": "quadenv/Hover-v0",
        "env_kwargs": dict(INTERFACE),
        "num_envs": 64,
        "timesteps": 4096,
        "hyperparams": {"n_steps": 64, "batch_size": 256, "policy_kwargs": {"log_std_init": -4.5}},
        "pretrain": {
            "teacher": "lqr",
            "rounds": 3,
            "steps_per_round": 128,
            "epochs": 30,
            "batch_size": 256,
            "critic_warmup": 8192,
        },
        "eval": {"freq": 0},
        "checkpoint_freq": 0,
        "progress_bar": False,
    }
    values.update(changes)
    from quadenv.config import from_mapping

    return from_mapping(TrainConfig, values)


def fly(predict, steps=300, n=8, seed=50_000):
    """Final distances to the target of n hover flights [m], and whether any crashed."""
    env = gym.make_vec("quadenv/Hover-v0", num_envs=n, **INTERFACE)
    obs, info = env.reset(seed=seed)
    crashed = np.zeros(n, dtype=bool)
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(predict(obs))
        crashed |= terminated
    target = np.asarray(env.task.target)
    return np.linalg.norm(info["state"][:, 0:3] - target, axis=1), crashed


@pytest.fixture(scope="module")
def cloned():
    torch.manual_seed(0)
    cfg = config()
    env = make_env(cfg, cfg.num_envs, cfg.seed, training=True)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", n_steps=64, batch_size=256,
                policy_kwargs={"log_std_init": -4.5})  # fmt: skip
    before = [p.detach().clone() for p in model.policy.parameters()]
    stats = pretrain.clone_teacher(model, env, cfg)
    return cfg, model, stats, before


def test_the_clone_acts_as_its_teacher_and_flies_to_the_target(cloned):
    cfg, model, stats, _ = cloned
    assert stats["env_steps"] == 3 * 128 * 64 and stats["samples"] == stats["env_steps"]
    assert stats["loss_per_round"][-1] < stats["loss_per_round"][0]
    teacher = LQRPolicy(gym.make_vec("quadenv/Hover-v0", num_envs=8, **INTERFACE))

    def student(obs):
        return model.predict(obs, deterministic=True)[0]

    # on states of the student's own flights the actions agree with the teacher's
    env = gym.make_vec("quadenv/Hover-v0", num_envs=8, **INTERFACE)
    obs, _ = env.reset(seed=60_000)
    gaps = []
    for _ in range(100):
        action = student(obs)
        gaps.append(np.abs(action - teacher.predict(obs)[0]).mean())
        obs, *_ = env.step(action)
    # (64 training envs see 64 starts: the first steps from new starts agree less)
    assert np.mean(gaps[30:]) < 0.05 and np.mean(gaps) < 0.1
    # whatever the teacher: the clone holds the target from the perturbed starts (an untrained
    # policy crashes or drifts away in 3 s)
    distances, crashed = fly(student)
    assert not crashed.any() and distances.max() < 0.1
    untrained = PPO("MlpPolicy", make_env(cfg, 4, 0, training=True), seed=1, device="cpu")
    far, crashed_untrained = fly(lambda obs: untrained.predict(obs, deterministic=True)[0])
    assert crashed_untrained.any() or far.min() > 0.3


def test_the_critic_warm_up_holds_the_actor(cloned):
    cfg, model, _, _ = cloned
    actor = [p.detach().clone() for p in pretrain.actor_parameters(model.policy)]
    critic = [p.detach().clone() for p in model.policy.value_net.parameters()]
    model.learn(512, callback=pretrain.hold_callback(cfg.pretrain))  # within critic_warmup
    for before, after in zip(actor, pretrain.actor_parameters(model.policy)):
        assert torch.equal(before, after)
    assert any(not torch.equal(b, a) for b, a in zip(critic, model.policy.value_net.parameters()))
    # after the warm-up the actor learns; hold_log_std keeps the exploration's scale
    held = pretrain.PretrainConfig(teacher="lqr", critic_warmup=0, hold_log_std=True)
    model.learn(512, callback=pretrain.hold_callback(held), reset_num_timesteps=False)
    after = pretrain.actor_parameters(model.policy)
    assert torch.equal(actor[-1], after[-1])  # the log standard deviation
    assert any(not torch.equal(b, a) for b, a in zip(actor[:-1], after[:-1]))


def test_a_run_with_pretraining_reports_it(tmp_path):
    result = train(config(out=str(tmp_path), name="bc"))
    summary = result.summary
    assert summary["pretrain"]["teacher"] == "lqr"
    assert summary["pretrain"]["env_steps"] == 3 * 128 * 64
    assert summary["env_steps"] >= 4096  # the RL run's alone
    assert (tmp_path / "bc" / "agent").is_dir()


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"pretrain": {"teacher": "pid"}}, "pretrain.teacher"),
        ({"pretrain": {"teacher": "random"}}, "pretrain.teacher"),
        ({"pretrain": {"teacher": "lqr", "rounds": 0}}, "pretrain.rounds"),
        ({"pretrain": {"teacher": "lqr", "critic_warmup": -1}}, "pretrain.critic_warmup"),
        ({"pretrain": {"teacher": "lqr", "hold_log_std": "yes"}}, "pretrain.hold_log_std"),
        ({"pretrain": {"teacher": "lqr"}, "algo": "sac"}, "supports algo ppo"),
        ({"pretrain": {"teacher": "lqr"}, "normalize": {"obs": True}}, "normalize.obs"),
        ({"pretrain": {"teacher": "track_pd"}}, "track_pd"),
    ],
)
def test_bad_pretraining_settings_raise(changes, match):
    with pytest.raises(ValueError, match=match):
        config(**changes)
