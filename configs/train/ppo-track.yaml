# PPO on quadenv/Track-v0: the shipped agent agents/ppo-track (quadenv train --config train/ppo-track).
# The task's own reward (its env card) and ppo-hover's settings: the default course, Section 5's jounce
# legs through the L course, observed as the reference's error now and ahead. Evolution strategies
# then tune the exported model on the benchmark's metric, the RMS error to the reference.
env_id: quadenv/Track-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop damps, PPO steers
  include_last_action: true        # the policy sees what it commanded last
  disturbances:                    # as ppo-hover's, a little milder
    mass_range: 0.2                # mass and inertia each drawn within +-20 % per episode
    inertia_range: 0.2
    k_range: 0.05                  # thrust and torque coefficients within +-5 %
    b_range: 0.05
    gust_std: 0.5                  # m/s: a slowly wandering wind (an Ornstein-Uhlenbeck process)
    gust_timescale: 3.0            # s
    observation_noise_std: 0.005   # in the units of each observation entry
algo: ppo
num_envs: 64                       # one native vector env; 64 x 128-step rollouts = 8192 samples
seed: 0                            # training envs 0..63; evaluation 10000..10031; benchmark 100000..
timesteps: 3000000                 # the learning rate decays to 0 by then
finetune:                          # evolution strategies on the exported model (docs/training.md)
  iterations: 400                  # x 32 policies x 16 episodes of 2500 steps: 512 M env steps
  pairs: 16                        # antithetic pairs of directions per iteration
  episodes: 16                     # the same 16 flights of the course for all 32 policies
  sigma: 0.003                     # the directions' scale in the actor's parameters
  learning_rate: 5.0e-4            # Adam's step on the parameters
  tilt_limit_deg: 60               # scored as a crash beyond 60 degrees: a margin to the task's 75
  eval_every: 25                   # the best of the evaluations (64 episodes) is exported
hyperparams:
  n_steps: 128
  batch_size: 2048                 # four minibatches per epoch
  n_epochs: 5                      # half SB3's 10: fewer optimiser steps per sample, as many samples
  gamma: 0.99                      # a 1 s horizon at 100 Hz: what the approach and the hold need
  gae_lambda: 0.95
  learning_rate: lin_5e-4          # linear decay to 0 (at 1.5e-3 it learns, then collapses)
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: true                    # state-dependent exploration (docs/training.md)
  sde_sample_freq: 8
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -3.0             # gSDE's exploration matrix: exp(-3) = 0.05 per feature
normalize:
  obs: false                       # the raw observation is well scaled (docs/training.md)
  reward: true                     # returns scaled to unit variance for the value function
eval:
  freq: 500000
  episodes: 64
checkpoint_freq: 1000000
progress_bar: false
