# PPO on quadenv/Hover-v0 around the shipped agent's config (quadenv sweep --config sweep/ppo-hover).
# docs/scaling.md: running it here or on a cluster, and what a trial costs.
base: train/ppo-hover-plain          # every trial is this training config plus its draws
overrides:                           # the same for every trial
  - timesteps=3000000                # the shipped budget: draws compete on what ships (~3 min a trial)
  - checkpoint_freq=0                # trials are short and ASHA stops many: checkpoints only cost disk
  - eval.freq=250000                 # 12 evaluations a trial: the rungs ASHA compares trials at
space:
  hyperparams.learning_rate:         # the setting PPO is most sensitive to; decayed linearly to 0,
    loguniform: [1.0e-4, 1.0e-3]     # as shipped (a fixed rate regresses late)
    template: "lin_{}"
  hyperparams.n_epochs: {choice: [3, 5, 10]}           # optimiser passes per rollout: 5 ships
  hyperparams.batch_size: {choice: [1024, 2048, 4096]} # 8, 4 or 2 minibatches of a 8192 rollout
  hyperparams.gae_lambda: {uniform: [0.9, 0.99]}       # bias against variance of the advantages
  hyperparams.clip_range: {uniform: [0.1, 0.3]}        # how far one update moves the policy
  env_kwargs.reward.alive: {uniform: [0.25, 1.0]}      # what flying pays: it must outweigh the error
  env_kwargs.reward.position: {uniform: [0.25, 1.0]}   # the linear pull from anywhere
  env_kwargs.reward.proximity: {uniform: [0.5, 2.0]}   # the reward for holding the target exactly
metric: rms_position_error_m         # what the benchmark ranks hover agents by (min)
num_samples: 16                      # TPE needs some random draws before it models the space
searcher: optuna                     # TPE: later draws go where earlier ones did well
scheduler: asha                      # stops the trailing half at each rung (reduction_factor 2)
grace_period: 750000                 # no trial is judged before 0.75 M steps: early RMS says little
max_concurrent_trials: 2             # two trials at once fill two cores (raise it on a cluster)
resources_per_trial: {cpu: 1}        # one env-stepping, one-torch-thread process per trial
out: runs/sweeps
