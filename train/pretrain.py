"""Behaviour cloning of a teacher before the reinforcement-learning run: DAgger into the policy.

PPO from a random policy settles on the hover task well short of the LQR (docs/training.md): the
first millions of steps go to finding any flight at all, and a Gaussian policy with the
exploration that finding needs is then tuned for flying noisily. A teacher that already flies
well removes both costs. ``pretrain.teacher`` names a baseline (``lqr``, ``mpc``, ``cascade``,
... : :data:`quadenv.train.policies.BASELINES`); before ``model.learn``:

1. **DAgger** (Ross, Gordon and Bagnell, 2011). ``rounds`` rounds of ``steps_per_round`` vector
   steps on the training envs (their disturbances and randomised vehicles included): the first
   round flies the teacher, the later ones the policy being cloned, and every visited observation
   is labelled with the teacher's action for it (clipped to the action space). After each round
   the policy's mean action is fitted to all labels so far by least squares (Adam, ``epochs``
   passes in minibatches of ``batch_size``). Flying the student's own states is what keeps the
   clone from drifting off the teacher's states, where plain cloning fails.
2. **Critic warm-up.** For the first ``critic_warmup`` env steps of the RL run the actor's
   parameters (its layers, its action layer and its log standard deviation) are held, so that
   the value function fits the cloned policy before the advantages move it; then PPO goes on as
   configured. ``hold_log_std`` holds the log standard deviation for the whole run, which keeps
   the exploration at the configured scale (``log_std_init``): a small one, so that PPO fine-tunes
   the flight it inherited instead of re-learning a noisy one.

The teacher sees what the policy sees (the raw observation; ``normalize.obs`` must be false) and
flies the nominal vehicle it knows, as in the benchmark. Its env steps are counted apart from the
RL run's (``summary.json``: ``pretrain``). Only ``ppo`` (SB3's actor-critic policies) is
supported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from quadenv.config import check_count, check_number


@dataclass(frozen=True)
class PretrainConfig:
    """Behaviour cloning before the RL run (module docstring); off while ``teacher`` is None."""

    teacher: str | None = None
    rounds: int = 6
    steps_per_round: int = 256
    epochs: int = 30
    batch_size: int = 4096
    learning_rate: float = 1e-3
    critic_warmup: int = 300_000
    hold_log_std: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.teacher is not None:
            from quadenv.train.policies import BASELINES

            if self.teacher not in BASELINES or self.teacher == "random":
                known = [b for b in BASELINES if b != "random"]
                raise ValueError(
                    f"pretrain.teacher must be a baseline's name {known}, got {self.teacher!r}"
                )
        for name in ("rounds", "steps_per_round", "epochs", "batch_size"):
            set_(self, name, check_count(f"pretrain.{name}", getattr(self, name)))
        set_(self, "learning_rate", check_number("pretrain.learning_rate", self.learning_rate,
                                                 low=0.0, low_open=True))  # fmt: skip
        warmup = self.critic_warmup
        if isinstance(warmup, float) and warmup.is_integer():
            warmup = int(warmup)
        if isinstance(warmup, bool) or not isinstance(warmup, int) or warmup < 0:
            raise ValueError(f"pretrain.critic_warmup must be a non-negative integer, got {warmup!r}")
        set_(self, "critic_warmup", warmup)
        if not isinstance(self.hold_log_std, bool):
            raise ValueError(f"pretrain.hold_log_std must be true or false, got {self.hold_log_std!r}")

    @property
    def enabled(self) -> bool:
        return self.teacher is not None


def check_pretrain(config) -> None:
    """``ValueError`` where a train config's pretraining cannot run: another algorithm than PPO,
    a normalised observation, or a teacher that does not fly the task."""
    pre = config.pretrain
    if not pre.enabled:
        return
    if config.algo != "ppo":
        raise ValueError(f"pretrain.teacher: behaviour cloning supports algo ppo, not {config.algo!r}")
    if config.normalize.obs:
        raise ValueError(
            "pretrain.teacher needs normalize.obs: false (the teacher and the policy see the raw"
            " observation)"
        )
    from gymnasium.envs.registration import registry

    from quadenv.train.policies import resolve

    if config.env_id not in registry:  # the env id's own check reports it (nothing is imported)
        return
    source = resolve(pre.teacher)
    if not source.applies_to(config.env_id):
        raise ValueError(f"pretrain.teacher {pre.teacher!r} {source.why_not(config.env_id)}")


def _mean_action(policy, obs):
    """The policy's mean action (before clipping) for a batch of observations, differentiable."""
    return policy.get_distribution(obs).distribution.mean


def clone_teacher(model, env, config) -> dict:
    """DAgger of ``config.pretrain.teacher`` into ``model``'s policy on the run's training env
    ``env`` (``VecNormalize`` over ``VecMonitor`` over the native vector env: the rounds step the
    native one, so that no cloning episode counts as an RL episode). Returns what it did, for the
    run's summary."""
    import gymnasium as gym
    import torch

    from quadenv.train.policies import resolve

    pre = config.pretrain
    started = time.perf_counter()
    quad = env.unwrapped  # SB3's: the innermost VecEnv, the native vector env's adapter
    n = quad.num_envs
    spec = gym.make_vec(config.env_id, num_envs=n, **config.env_kwargs)  # what the teacher reads
    teacher = resolve(pre.teacher).build(spec, None, config.seed)
    policy = model.policy
    low = torch.as_tensor(quad.action_space.low, dtype=torch.float32)
    high = torch.as_tensor(quad.action_space.high, dtype=torch.float32)
    optimiser = torch.optim.Adam(policy.parameters(), lr=pre.learning_rate)
    generator = torch.Generator().manual_seed(config.seed)
    observations, labels, losses = [], [], []
    obs = quad.reset()
    starts = np.ones(n, dtype=bool)
    for round_ in range(pre.rounds):
        for _ in range(pre.steps_per_round):
            label, _ = teacher.predict(obs, episode_start=starts)
            label = np.clip(
                np.asarray(label, dtype=np.float32), quad.action_space.low, quad.action_space.high
            )
            observations.append(obs.copy())
            labels.append(label)
            if round_ == 0:
                action = label
            else:
                with torch.no_grad():
                    mean = _mean_action(policy, torch.as_tensor(obs, dtype=torch.float32))
                action = torch.clamp(mean, low, high).numpy()
            obs, _, starts, _ = quad.step(action)
        x = torch.as_tensor(np.concatenate(observations), dtype=torch.float32)
        y = torch.as_tensor(np.concatenate(labels), dtype=torch.float32)
        for _ in range(pre.epochs):
            order = torch.randperm(x.shape[0], generator=generator)
            for k in range(0, x.shape[0], pre.batch_size):
                rows = order[k : k + pre.batch_size]
                loss = ((_mean_action(policy, x[rows]) - y[rows]) ** 2).mean()
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
        with torch.no_grad():
            losses.append(float(((_mean_action(policy, x) - y) ** 2).mean()))
    spec.close()
    policy.optimizer = policy.optimizer_class(  # a fresh optimiser state for the RL run
        policy.parameters(), lr=model.lr_schedule(1.0), **policy.optimizer_kwargs
    )
    return {
        "teacher": pre.teacher,
        "env_steps": pre.rounds * pre.steps_per_round * n,
        "samples": int(x.shape[0]),
        "loss_per_round": [round(v, 8) for v in losses],
        "wall_time_s": round(time.perf_counter() - started, 2),
    }


def actor_parameters(policy) -> list:
    """The parameters of an SB3 actor-critic policy's actor: its layers, its action layer and
    its log standard deviation (not the shared features, which its MLP policies lack)."""
    return [
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
        policy.log_std,
    ]


def hold_callback(pretrain: PretrainConfig):
    """The callback that holds the actor for the first ``critic_warmup`` env steps (and the log
    standard deviation for the whole run where ``hold_log_std``)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class HoldActor(BaseCallback):
        def _on_training_start(self) -> None:
            self._set(self.num_timesteps < pretrain.critic_warmup)

        def _on_rollout_end(self) -> None:  # before the update of this rollout
            self._set(self.num_timesteps < pretrain.critic_warmup)

        def _on_step(self) -> bool:
            return True

        def _set(self, held: bool) -> None:
            for parameter in actor_parameters(self.model.policy):
                parameter.requires_grad_(not held)
            if pretrain.hold_log_std:
                self.model.policy.log_std.requires_grad_(False)

    return HoldActor()
