env_id: quadenv/Track-v0
env_kwargs:
  action_mode: thrust_rates
  include_last_action: true
algo: ppo
hyperparams:
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 64
      - 64
    log_std_init: -1.0
num_envs: 64
seed: 0
timesteps: 3000000
time_limit_s: null
normalize:
  obs: false
  reward: true
  clip_obs: 10.0
  clip_reward: 10.0
eval:
  freq: 250000
  episodes: 32
  seed: 10000
checkpoint_freq: 1000000
torch_threads: 1
progress_bar: false
out: /tmp/q/ship
name: ppo-track
