# PPO hyperparameters for rl-zoo3 (https://github.com/DLR-RM/rl-baselines3-zoo), keyed by env id:
#   python -m rl_zoo3.train --algo ppo --env quadenv/Hover-v0 --gym-packages quadenv \
#       --conf-file configs/rl_zoo3/ppo.yml \
#       --eval-env-kwargs action_mode:"'thrust_rates'" include_last_action:True
# rl-zoo3 (>= 2.8) builds its training envs with env_kwargs below but its evaluation env with the
# command line's --env-kwargs or --eval-env-kwargs only: give them (as above), or --eval-freq -1.
# The values are those of configs/train/ppo-hover-plain.yaml (PPO without gSDE; docs/training.md).
quadenv/Hover-v0:
  # many envs and large batches keep the optimiser's share of the wall time low
  n_envs: 64
  policy: MlpPolicy  # the observation is a flat vector
  n_timesteps: !!float 3e6  # the learning rate decays to 0 by then (longer runs regress midway)
  # the raw observation is well scaled; normalising it amplifies R_IB's tiny variances and trains
  # worse (docs/training.md); returns normalised for the value function
  normalize: "{'norm_obs': False, 'norm_reward': True}"
  n_steps: 128  # per env and update: 8192 samples with 64 envs, and frequent updates
  batch_size: 2048  # four minibatches per epoch: few optimiser steps per sample
  n_epochs: 5  # half SB3's 10 passes over the large rollout
  gamma: 0.99  # a horizon of ~100 steps (1 s) in a 10 s episode
  gae_lambda: 0.95  # SB3's default bias-variance trade-off
  learning_rate: lin_3e-4  # decays linearly to 0: a fixed rate regresses late
  clip_range: 0.2  # SB3's default
  ent_coef: 0.0  # exploration comes from the start std below
  # small networks are fast on 2 cores; a start std of exp(-1) = 0.37: 18 % of the range [-1, 1]
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
  env_kwargs:
    action_mode: thrust_rates  # collective thrust and body rates: trained best (docs/training.md)
    include_last_action: true  # the policy sees its last command, for smooth commands
