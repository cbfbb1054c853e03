# PPO on quadenv/Hover-v0 (quadenv train --config train/ppo-hover)
env_id: quadenv/Hover-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop stabilises, PPO steers
  include_last_action: true        # the policy sees what it commanded (smooth, learnable dynamics)
algo: ppo
num_envs: 64                       # one native vector env; 64 x 128-step rollouts = 8192 samples
timesteps: 3000000
hyperparams:
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99                      # a 1 s horizon at 100 Hz: what the approach and hold need
  gae_lambda: 0.95
  learning_rate: lin_3e-4          # linear decay to 0: no late regression
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -1.0             # std 0.37: exploration without crashing at once
normalize:
  obs: true
  reward: true
