# PPO on quadenv/Hover-v0 in seconds: quadenv train --config train/hover-fast beats the PD cascade on
# the benchmark's hover suite within 30 s of whole-process wall time on 2 cores
# (benchmarks/training.py measures it per seed; docs/training.md has the figures).
env_id: quadenv/Hover-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop damps, PPO steers
  include_last_action: true        # the policy sees what it commanded last
algo: ppo
num_envs: 64                       # one native vector env; 64 x 128-step rollouts = 8192 samples
seed: 0                            # training envs 0..63; evaluation 10000..10031; benchmark 100000..
timesteps: 400000                  # the learning rate decays to 0 by then
time_limit_s: 24                   # on a slower or busy machine, stop and export the best so far
hyperparams:
  n_steps: 128
  batch_size: 2048                 # four minibatches per epoch
  n_epochs: 5
  gamma: 0.99                      # a 1 s horizon at 100 Hz: what the approach and the hold need
  gae_lambda: 0.95
  learning_rate: lin_2e-3          # linear decay to 0 over the budget: large while it learns to fly
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: true                    # state-dependent exploration: the noise is a function of the
  sde_sample_freq: 8               # state, redrawn every 8 steps (80 ms), so a flight explores a
                                   # coherent manoeuvre instead of jitter: the approach is bolder
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -3.0             # gSDE's exploration matrix: exp(-3) = 0.05 per feature
normalize:
  obs: false                       # the raw observation is well scaled (m, m/s, rad/s, R, actions)
  reward: true                     # returns scaled to unit variance for the value function
eval:
  freq: 100000
  episodes: 32
checkpoint_freq: 0                 # no checkpoints: a run of seconds is run again, not resumed
name: hover-fast                   # the run folder runs/hover-fast
progress_bar: false
