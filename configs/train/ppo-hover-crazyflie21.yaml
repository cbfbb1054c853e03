# PPO on quadenv/Hover-v0 with the Crazyflie 2.1 preset: the shipped agent agents/ppo-hover-crazyflie21
# (quadenv train --config train/ppo-hover-crazyflie21). Trained across the gap to the real vehicle
# (docs/model.md): a command latency of 0-2 control steps, a motor lag drawn per episode, a
# randomised vehicle, gusts and sensor noise. The policy starts as a clone of the Crazyflie's LQR
# (behaviour cloning, docs/training.md; with the integral action that the observation's
# error_integral gives it), which PPO then fine-tunes on those envs, and evolution strategies then
# tune on the benchmark's metric, the RMS position error.
env_id: quadenv/Hover-v0
env_kwargs:
  params: crazyflie21              # Bitcraze's Crazyflie 2.1 (docs/model.md)
  action_mode: thrust_rates        # body-rate set-points, as the Crazyflie's firmware takes them
  action_history: 16               # the policy sees its last 16 commands (160 ms): what the lagging
                                   # rotors and the latency are doing, as the LQR's motor model knows
  error_integral: 0.2              # m s: and the integral of its position error, which cancels a
  error_integral_radius: 0.1       #   steady force (a battery's weight); summed within 0.1 m only
  disturbances:
    action_delay: [0, 2]           # 0-20 ms from the policy's output to the motors, per episode
    motor_tau_range: [0.055, 0.09] # s: the motor lag around the identified 72 ms, per episode
    mass_range: 0.1                # mass and inertia each within +-10 % (a battery, a camera)
    inertia_range: 0.1
    k_range: 0.05                  # thrust and torque coefficients within +-5 % (propellers)
    b_range: 0.05
    gust_std: 0.3                  # m/s: a slowly wandering draught (Ornstein-Uhlenbeck)
    gust_timescale: 3.0            # s
    observation_noise_std: 0.005   # in the units of each observation entry
algo: ppo
num_envs: 128                      # one native vector env; 128 x 128-step rollouts = 16384 samples
seed: 0                            # training envs 0..127; evaluation 10000..10063; benchmark 100000..
timesteps: 1000000                 # PPO's env steps after the cloning (its own are in summary.json)
pretrain:
  teacher: lqr                     # the LQR with the Crazyflie's weights and its motor-lag model
  rounds: 6                        # DAgger: the LQR flies the first round, the clone the others
  steps_per_round: 256             # x 128 envs: 197 k labelled observations in all
  epochs: 30
  critic_warmup: 300000            # the value function fits the clone before the policy moves
  hold_log_std: true               # the exploration stays at log_std_init
finetune:                          # evolution strategies on the exported model (docs/training.md)
  iterations: 600                  # x 128 policies x 32 episodes of 1000 steps: 2458 M env steps
  pairs: 64                        # antithetic pairs of directions per iteration
  episodes: 32                     # the same 32 starts for all 128 policies of an iteration
  sigma: 0.003                     # the directions' scale in the actor's parameters
  learning_rate: lin_8e-4          # Adam's step on the parameters, decaying linearly to 0
  tilt_limit_deg: 60               # scored as a crash beyond 60 degrees: a margin to the task's 75
  eval_every: 25                   # the best of the evaluations (64 episodes) is exported
hyperparams:
  n_steps: 128
  batch_size: 4096                 # four minibatches per epoch
  n_epochs: 5
  gamma: 0.99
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
  reward: true
eval:
  freq: 250000
  episodes: 64
checkpoint_freq: 0
progress_bar: false
name: ppo-hover-crazyflie21
