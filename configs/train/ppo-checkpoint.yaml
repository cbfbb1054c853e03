# PPO on quadenv/Checkpoint-v0: the shipped agent agents/ppo-checkpoint
# (quadenv train --config train/ppo-checkpoint); docs/training.md explains the reward.
env_id: quadenv/Checkpoint-v0
env_kwargs:
  action_mode: thrust_rates        # as on hover
  include_last_action: true
  layout: random                   # a new course every episode: the L course is one of many
  # the task's own reward (its env card; docs/training.md): no alive bonus, crash 50, approach 10
algo: ppo
num_envs: 64
seed: 0
timesteps: 12000000                # the learning rate decays to 0 by then
hyperparams:
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99                      # a 1 s horizon: progress sooner is worth more
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -1.0
normalize:
  obs: false                       # as on hover (docs/training.md)
  reward: true
eval:
  freq: 1000000
  episodes: 32
checkpoint_freq: 2000000
