# SAC on quadenv/Hover-v0 (quadenv train --config train/sac-hover); compared with PPO on the same
# wall time in docs/training.md (--set time_limit_s=...)
env_id: quadenv/Hover-v0
env_kwargs:
  action_mode: thrust_rates        # the interface PPO trains best with (docs/training.md)
  include_last_action: true
algo: sac
num_envs: 16                       # 16 transitions per gradient round: collection stays cheap
timesteps: 1000000
hyperparams:
  buffer_size: 1000000             # 1000 episodes of 10 s
  batch_size: 256
  learning_starts: 10000           # ten episodes of the initial policy first
  learning_rate: 3.0e-4
  gamma: 0.99                      # a 1 s horizon, as PPO's
  tau: 0.005
  train_freq: 1                    # every vector step (16 transitions) ...
  gradient_steps: 4                # ... four gradient steps: one per 4 transitions
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]           # SB3's 256 x 256 costs twice the wall time per gradient step
normalize:
  obs: false                       # as PPO: the raw observation is well scaled (docs/training.md)
  reward: false
eval:
  freq: 100000
