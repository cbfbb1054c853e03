# PPO on quadenv/Hover-v0: the shipped agent agents/ppo-hover (quadenv train --config train/ppo-hover).
# The task's own reward (its env card); docs/training.md explains the settings.
env_id: quadenv/Hover-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop damps, PPO steers
  include_last_action: true        # the policy sees what it commanded last
  disturbances:                    # trained for the vehicle it may meet, not the nominal one alone
    mass_range: 0.2                # mass and inertia each drawn within +-20 % per episode
    inertia_range: 0.2
    k_range: 0.05                  # thrust and torque coefficients within +-5 %
    b_range: 0.05
    gust_std: 0.5                  # m/s: a slowly wandering wind (an Ornstein-Uhlenbeck process
    gust_timescale: 3.0            # s   drawn from its stationary law at reset)
    observation_noise_std: 0.005   # in the units of each observation entry
algo: ppo
num_envs: 128                      # one native vector env; 128 x 128-step rollouts = 16384 samples
seed: 0                            # training envs 0..127; evaluation 10000..10031; benchmark 100000..
timesteps: 4000000                 # the learning rate decays to 0 by then
hyperparams:
  n_steps: 128
  batch_size: 4096                 # four minibatches per epoch
  n_epochs: 5                      # half SB3's 10: fewer optimiser steps per sample, as many samples
  gamma: 0.99                      # a 1 s horizon at 100 Hz: what the approach and the hold need
  gae_lambda: 0.95
  learning_rate: lin_5e-4          # linear decay to 0: from 1e-3, rare starts fly away
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: true                    # state-dependent exploration (docs/training.md)
  sde_sample_freq: 8
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -3.0             # gSDE's exploration matrix: exp(-3) = 0.05 per feature
normalize:
  obs: false                       # the raw observation is well scaled (m, m/s, rad/s, R, actions)
  reward: true                     # returns scaled to unit variance for the value function
eval:
  freq: 500000
  episodes: 128                    # the best model chosen on 128 starts, so a rare failure shows
checkpoint_freq: 1000000
progress_bar: false
