# PPO on quadenv/Hover-v0: the shipped agent agents/ppo-hover (quadenv train --config train/ppo-hover).
# The policy starts as a clone of the MPC (behaviour cloning, docs/training.md; with the integral
# action that the observation's error_integral gives it), which PPO then
# fine-tunes on randomised vehicles and disturbances with the task's own reward (its env card), and
# evolution strategies then tune on the benchmark's metric, the RMS position error.
env_id: quadenv/Hover-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop damps, PPO steers
  action_history: 16               # the policy sees its last 16 commands (160 ms): with its error, how
                                   #   the vehicle answers them (its mass, its lag)
  error_integral: 0.2              # m s: and the integral of its position error, which cancels a
  error_integral_radius: 0.1       #   steady force; summed within 0.1 m of the target only
  disturbances:                    # trained for the vehicle it may meet, not the nominal one alone
    mass_range: 0.3                # mass within +-30 % per episode, so the benchmark's +-20 %
    inertia_range: 0.2             #   vehicles lie inside it; inertia within +-20 %
    k_range: 0.05                  # thrust and torque coefficients within +-5 %
    b_range: 0.05
    gust_std: 0.5                  # m/s: a slowly wandering wind (an Ornstein-Uhlenbeck process
    gust_timescale: 3.0            # s   drawn from its stationary law at reset)
    observation_noise_std: 0.005   # in the units of each observation entry
algo: ppo
num_envs: 128                      # one native vector env; 128 x 128-step rollouts = 16384 samples
seed: 0                            # training envs 0..127; evaluation 10000..10127; benchmark 100000..
timesteps: 1000000                 # PPO's env steps after the cloning (its own are in summary.json)
pretrain:
  teacher: mpc                     # constrained linear MPC at hover (quadenv.baselines.MPCPolicy)
  rounds: 6                        # DAgger: the MPC flies the first round, the clone the others
  steps_per_round: 256             # x 128 envs: 197 k labelled observations in all
  epochs: 30
  critic_warmup: 300000            # the value function fits the clone before the policy moves
  hold_log_std: true               # the exploration stays at log_std_init
finetune:                          # evolution strategies on the exported model (docs/training.md)
  iterations: 600                  # x 64 policies x 32 episodes of 1000 steps: 1229 M env steps
  pairs: 32                        # antithetic pairs of directions per iteration
  episodes: 32                     # the same 32 starts for all 64 policies of an iteration
  sigma: 0.003                     # the directions' scale in the actor's parameters
  learning_rate: lin_8e-4          # Adam's step on the parameters, decaying linearly to 0
  tilt_limit_deg: 60               # scored as a crash beyond 60 degrees: a margin to the task's 75
  eval_every: 25                   # the best of the evaluations (128 episodes) is exported
hyperparams:
  n_steps: 128
  batch_size: 4096                 # four minibatches per epoch
  n_epochs: 5
  gamma: 0.99                      # a 1 s horizon at 100 Hz: what the approach and the hold need
  gae_lambda: 0.95
  learning_rate: lin_1e-4          # small: it fine-tunes a policy that already flies
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: false                   # a small Gaussian noise (1 % of the action range) explores
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -4.5             # exp(-4.5) = 0.011
normalize:
  obs: false                       # the teacher and the policy see the raw observation
  reward: true                     # returns scaled to unit variance for the value function
eval:
  freq: 250000
  episodes: 128                    # the best model chosen on 128 starts, so a rare failure shows
checkpoint_freq: 0
progress_bar: false
