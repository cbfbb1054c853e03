# PPO on quadenv/Track-v0 in well under a minute: quadenv train --config train/track-fast
# (benchmarks/training.py measures its time to beat track_pd per seed; docs/training.md). The policy
# starts as a clone of the LQR (behaviour cloning, docs/training.md), which PPO then fine-tunes.
env_id: quadenv/Track-v0
env_kwargs:
  action_mode: thrust_rates        # body-rate set-points: the inner rate loop damps, PPO steers
  include_last_action: true        # the policy sees what it commanded last
algo: ppo
num_envs: 64                       # one native vector env; 64 x 128-step rollouts = 8192 samples
seed: 0                            # training envs 0..63; evaluation 10000..10031; benchmark 100000..
timesteps: 100000                  # PPO's env steps after the cloning (the actor held for the first half)
time_limit_s: 60                   # on a slower or busy machine, stop and export the best so far
pretrain:
  teacher: lqr                     # the LQR with the reference's feed-forward (quadenv.baselines.LQRPolicy)
  rounds: 3                        # DAgger: the LQR flies the first round, the clone the others
  steps_per_round: 896             # a whole course (2500 steps) per round and env: 172 k labels in all
  epochs: 30
  critic_warmup: 50000             # the value function fits the clone before the policy moves
  hold_log_std: true               # the exploration stays at log_std_init
hyperparams:
  n_steps: 128
  batch_size: 2048                 # four minibatches per epoch
  n_epochs: 5
  gamma: 0.99                      # a 1 s horizon at 100 Hz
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
  freq: 50000
  episodes: 32
checkpoint_freq: 0                 # no checkpoints: a short run is run again, not resumed
name: track-fast                   # the run folder runs/track-fast
progress_bar: false
