# PPO on quadenv/Checkpoint-v0 in about a minute: quadenv train --config train/checkpoint-fast
# (benchmarks/training.py measures its time to beat the cascade per seed; docs/training.md).
env_id: quadenv/Checkpoint-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop damps, PPO steers
  include_last_action: true        # the policy sees what it commanded last
  layout: random                   # a new course every episode: the L course is one of many
algo: ppo
num_envs: 64                       # one native vector env; 64 x 128-step rollouts = 8192 samples
seed: 0                            # training envs 0..63; evaluation 10000..10031; benchmark 100000..
timesteps: 1500000                 # the learning rate decays to 0 by then
time_limit_s: 120                  # on a slower or busy machine, stop and export the best so far
hyperparams:
  n_steps: 128
  batch_size: 2048                 # four minibatches per epoch
  n_epochs: 5
  gamma: 0.99                      # a 1 s horizon: progress sooner is worth more
  gae_lambda: 0.95
  learning_rate: lin_2e-3          # linear decay to 0 over the budget
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: true                    # state-dependent exploration (docs/training.md)
  sde_sample_freq: 8
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -3.0             # gSDE's exploration matrix: exp(-3) = 0.05 per feature
normalize:
  obs: false                       # the raw observation is well scaled (docs/training.md)
  reward: true
eval:
  freq: 250000
  episodes: 32
checkpoint_freq: 0                 # no checkpoints: a short run is run again, not resumed
name: checkpoint-fast              # the run folder runs/checkpoint-fast
progress_bar: false
