# The shipped PPO hover config over five seeds: the mean and 95 % interval of its final RMS error
# (quadenv sweep --config sweep/ppo-hover-seeds), how RL results are to be reported.
base: train/ppo-hover-plain          # PPO without gSDE on the nominal vehicle (docs/scaling.md)
overrides:
  - checkpoint_freq=0                # nothing is resumed from a seed run's checkpoints
space:
  seed: {grid: [0, 1, 2, 3, 4]}      # five training seeds (envs seed..seed+63; evaluation fixed)
metric: rms_position_error_m         # the figure the benchmark and docs report
num_samples: 1                       # once over the grid: one trial per seed
searcher: random                     # a grid is enumerated, not searched
scheduler: fifo                      # every seed trains to the end: stopping one would bias the mean
max_concurrent_trials: 2             # two seeds at once on two cores
resources_per_trial: {cpu: 1}
out: runs/sweeps
name: sweep-ppo-hover-seeds          # beside sweep/ppo-hover's folder (both default to the base's name)
