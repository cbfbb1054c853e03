# TD3 on quadenv/Hover-v0 (quadenv train --config train/td3-hover); compared with PPO on the same
# wall time in docs/training.md (--set time_limit_s=...)
env_id: quadenv/Hover-v0
env_kwargs:
  action_mode: thrust_rates        # the interface PPO trains best with (docs/training.md)
  include_last_action: true
algo: td3
num_envs: 16                       # 16 transitions per gradient round: collection stays cheap
timesteps: 1000000
hyperparams:
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000           # ten episodes first
  learning_rate: 1.0e-3            # TD3's own paper value
  gamma: 0.99
  tau: 0.005
  train_freq: 1                    # every vector step (16 transitions) ...
  gradient_steps: 4                # ... four gradient steps
  action_noise: {type: normal, sigma: 0.1}   # Gaussian exploration, 10 % of the action range
  policy_kwargs:
    net_arch: [128, 128]
normalize:
  obs: false
  reward: false
eval:
  freq: 100000
