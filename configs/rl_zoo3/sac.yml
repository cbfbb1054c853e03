# SAC hyperparameters for rl-zoo3, keyed by env id (usage and the evaluation env's kwargs: ppo.yml).
# An untuned starting point, rl-zoo3's usual continuous-control settings: SAC has not learned a
# hover on 2 cores in the wall time PPO takes (docs/training.md).
quadenv/Hover-v0:
  n_envs: 1  # one gradient step per env step; more envs collect faster than SAC trains on 2 cores
  policy: MlpPolicy  # the observation is a flat vector
  n_timesteps: !!float 1e6  # off-policy: fewer steps than PPO, each far dearer
  normalize: "{'norm_obs': False, 'norm_reward': False}"  # raw observations train better (docs/training.md)
  learning_rate: !!float 7.3e-4  # rl-zoo3's common SAC rate for continuous control
  buffer_size: 300000  # 300 episodes of 10 s
  batch_size: 256
  learning_starts: 10000  # ten episodes of random actions (most crash within a second) first
  ent_coef: auto  # entropy temperature learned
  gamma: 0.99  # a horizon of ~100 steps (1 s)
  tau: 0.01  # slow target networks
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[256, 256], log_std_init=-1.0)"  # the start std as in ppo.yml
  env_kwargs:
    action_mode: thrust_rates  # as in ppo.yml
    include_last_action: true
