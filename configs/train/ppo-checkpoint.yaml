# PPO on quadenv/Checkpoint-v0: the shipped agent agents/ppo-checkpoint
# (quadenv train --config train/ppo-checkpoint); docs/training.md explains the settings.
env_id: quadenv/Checkpoint-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop damps, PPO steers
  include_last_action: true        # the policy sees what it commanded last
  layout: random                   # a new course every episode: the L course is one of many
  reward:                          # the task's own reward (its env card; docs/training.md) but:
    attitude: 0.5                  # tilt costs more than the default 0.2, which flips 4 % of the
                                   # random courses over the 75-degree limit on randomised vehicles
  disturbances:                    # trained for the vehicle it may meet, not the nominal one alone
    mass_range: 0.25               # mass and inertia each drawn within +-25 % per episode
    inertia_range: 0.25
    k_range: 0.05                  # thrust and torque coefficients within +-5 %
    b_range: 0.05
    gust_std: 0.7                  # m/s: a slowly wandering wind (an Ornstein-Uhlenbeck process
    gust_timescale: 3.0            # s   drawn from its stationary law at reset)
    observation_noise_std: 0.005   # in the units of each observation entry
algo: ppo
num_envs: 64                       # one native vector env; 64 x 128-step rollouts = 8192 samples
seed: 0                            # training envs 0..63; evaluation 10000..10031; benchmark 100000..
timesteps: 5000000                 # the learning rate decays to 0 by then
hyperparams:
  n_steps: 128
  batch_size: 2048                 # four minibatches per epoch
  n_epochs: 5
  gamma: 0.99                      # a 1 s horizon: progress sooner is worth more
  gae_lambda: 0.95
  learning_rate: lin_1.5e-3        # linear decay to 0
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: true                    # state-dependent exploration (docs/training.md)
  sde_sample_freq: 8
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -3.0
normalize:
  obs: false                       # the raw observation is well scaled (docs/training.md)
  reward: true
eval:
  freq: 500000
  episodes: 64                     # the best model chosen on 64 courses, so a rare crash shows
checkpoint_freq: 1000000
progress_bar: false
