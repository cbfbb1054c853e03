# TD3 hyperparameters for rl-zoo3, keyed by env id (usage and the evaluation env's kwargs: ppo.yml).
# An untuned starting point, rl-zoo3's usual continuous-control settings; not yet shown to learn
# a hover here.
quadenv/Hover-v0:
  n_envs: 1  # one gradient step per env step
  policy: MlpPolicy  # the observation is a flat vector
  n_timesteps: !!float 1e6  # off-policy: fewer steps than PPO, each far dearer
  normalize: "{'norm_obs': False, 'norm_reward': False}"  # raw observations train better (docs/training.md)
  learning_rate: !!float 1e-3  # rl-zoo3's common TD3 rate
  buffer_size: 300000  # 300 episodes of 10 s
  batch_size: 256
  learning_starts: 10000  # ten episodes of random actions first
  gamma: 0.99  # a horizon of ~100 steps (1 s)
  train_freq: 1
  gradient_steps: 1
  noise_type: normal  # Gaussian exploration noise on the actions in [-1, 1]
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[400, 300])"
  env_kwargs:
    action_mode: thrust_rates  # as in ppo.yml
    include_last_action: true
