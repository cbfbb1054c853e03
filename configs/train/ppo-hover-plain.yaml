# PPO on quadenv/Hover-v0 without gSDE, on the nominal vehicle: the baseline of docs/scaling.md's sweep
# (quadenv train --config train/ppo-hover-plain; the shipped agent is train/ppo-hover's).
# The task's own reward (its env card), which docs/training.md explains.
env_id: quadenv/Hover-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop damps, PPO steers
  include_last_action: true        # the policy sees what it commanded last
algo: ppo
num_envs: 64                       # one native vector env; 64 x 128-step rollouts = 8192 samples
seed: 0                            # training envs 0..63; evaluation 10000..10031; benchmark 100000..
timesteps: 3000000                 # the learning rate decays to 0 by then (longer runs regress midway)
hyperparams:
  n_steps: 128
  batch_size: 2048                 # four minibatches per epoch
  n_epochs: 5                      # half SB3's 10: fewer optimiser steps per sample, as many samples
  gamma: 0.99                      # a 1 s horizon at 100 Hz: what the approach and the hold need
  gae_lambda: 0.95
  learning_rate: lin_3e-4          # linear decay to 0: a fixed rate regresses late
  clip_range: 0.2
  ent_coef: 0.0                    # exploration comes from the start std
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -1.0             # std exp(-1) = 0.37 at first: 18 % of the action range [-1, 1]
normalize:
  obs: false                       # the raw observation is well scaled (m, m/s, rad/s, R, actions);
                                   # normalising it amplifies R_IB's tiny variances and trained worse
  reward: true                     # returns scaled to unit variance for the value function
eval:
  freq: 250000
  episodes: 32
