env_id: quadenv/Hover-v0
env_kwargs:
  action_mode: thrust_rates
  action_history: 16
  error_integral: 0.2
  error_integral_radius: 0.1
  disturbances:
    mass_range: 0.3
    inertia_range: 0.2
    k_range: 0.05
    b_range: 0.05
    gust_std: 0.5
    gust_timescale: 3.0
    observation_noise_std: 0.005
algo: ppo
hyperparams:
  n_steps: 128
  batch_size: 4096
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_1e-4
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: false
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 64
      - 64
    log_std_init: -4.5
num_envs: 128
seed: 0
timesteps: 1000000
time_limit_s: null
normalize:
  obs: false
  reward: true
  clip_obs: 10.0
  clip_reward: 10.0
eval:
  freq: 250000
  episodes: 128
  seed: 10000
pretrain:
  teacher: mpc
  rounds: 6
  steps_per_round: 256
  epochs: 30
  batch_size: 4096
  learning_rate: 0.001
  critic_warmup: 300000
  hold_log_std: true
finetune:
  iterations: 600
  pairs: 32
  episodes: 32
  sigma: 0.003
  learning_rate: lin_8e-4
  crash_penalty: 1.0
  tilt_limit_deg: 60.0
  eval_every: 25
checkpoint_freq: 0
torch_threads: 1
progress_bar: false
out: runs
name: ppo-hover
